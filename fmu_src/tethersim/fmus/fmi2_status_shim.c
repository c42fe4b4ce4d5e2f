/*
 * tethersim FMI 2.0 status shim: the library of a pythonfmu FMU, in front of pythonfmu's own.
 *
 * pythonfmu 0.7 cannot return fmi2Error: its library answers every call with OK unless the slave's
 * do_step returns False (Discard) or Python raises (Fatal). Our slaves therefore report an error the
 * only way left to them, a log message with status fmi2Error (a parameter out of range, an initial
 * cable solve that failed, a fixed parameter set after initialisation), and the host is told OK.
 *
 * This shim is built as binaries/<platform>/<model>.so; pythonfmu's library moves to
 * <model>_pythonfmu.so beside it (SHIM_INNER_LIBRARY) and every fmi2 function is forwarded to it.
 * The shim passes its own logger to pythonfmu, which forwards every message unchanged to the host's
 * logger and notes the worst status logged during the current call. pythonfmu drops every message
 * while logging is off, so the shim keeps its logging on and filters instead: messages with status
 * Warning or worse always reach the host (FMI 2.0 leaves them to the FMU; an error the host never
 * hears of helps nobody), lower ones only while the host has logging on. One rule changes a status: a
 * call that returns OK or Warning while an Error or Fatal was logged during it returns that status.
 * Discard stays Discard (a retry with other inputs can succeed), and Fatal from pythonfmu stays Fatal.
 *
 * The Python. pythonfmu's library calls the Python C API without linking libpython: in a Python host
 * (fmpy, libcosimpy) the interpreter is there, in a C or C++ host it is not and dlopen fails with
 * "undefined symbol: _Py_NoneStruct". So before loading pythonfmu's library, unless the process already
 * has a Python (Py_IsInitialized resolvable), the shim loads the libpython the FMU was built with
 * (resources/tethersim_python.txt, written by the build: library=, home=, path=) with RTLD_GLOBAL, and
 * sets PYTHONHOME (when unset) and PYTHONPATH (the recorded site-packages before any the host has) so
 * that the interpreter pythonfmu starts finds its standard library, numpy and scipy. The environment
 * variables TETHERSIM_PYTHON_LIBRARY, TETHERSIM_PYTHONHOME and TETHERSIM_PYTHONPATH override the
 * record. If that library cannot be loaded, fmi2Instantiate logs one message saying which and how to
 * point the FMU at another Python, and returns NULL.
 *
 * Built by tethersim.fmus.build with the FMI 2.0 headers that fmpy ships; without a C compiler the FMU
 * keeps pythonfmu's library alone (and its statuses, and needs the host to provide Python).
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#ifndef SHIM_INNER_LIBRARY
#error "define SHIM_INNER_LIBRARY, the file name of pythonfmu's library beside this one"
#endif

typedef struct {
    fmi2Component inner;                /* pythonfmu's instance */
    fmi2CallbackFunctions host;         /* the host's callbacks */
    fmi2CallbackFunctions mine;         /* what pythonfmu gets: our logger, the rest the host's */
    fmi2Status worst_logged;            /* worst status logged during the current call */
    fmi2Boolean host_logging;           /* what the host asked for (instantiate, SetDebugLogging) */
} Shim;

/* Every function pythonfmu's library exports that the shim forwards (fmi2GetTypesPlatform and
 * fmi2GetVersion are constants the shim answers itself). */
#define SHIM_FUNCTIONS(X) \
    X(fmi2SetDebugLogging) X(fmi2Instantiate) X(fmi2FreeInstance) X(fmi2SetupExperiment) \
    X(fmi2EnterInitializationMode) X(fmi2ExitInitializationMode) X(fmi2Terminate) X(fmi2Reset) \
    X(fmi2GetReal) X(fmi2GetInteger) X(fmi2GetBoolean) X(fmi2GetString) \
    X(fmi2SetReal) X(fmi2SetInteger) X(fmi2SetBoolean) X(fmi2SetString) \
    X(fmi2GetFMUstate) X(fmi2SetFMUstate) X(fmi2FreeFMUstate) X(fmi2SerializedFMUstateSize) \
    X(fmi2SerializeFMUstate) X(fmi2DeSerializeFMUstate) X(fmi2GetDirectionalDerivative) \
    X(fmi2SetRealInputDerivatives) X(fmi2GetRealOutputDerivatives) X(fmi2DoStep) X(fmi2CancelStep) \
    X(fmi2GetStatus) X(fmi2GetRealStatus) X(fmi2GetIntegerStatus) X(fmi2GetBooleanStatus) X(fmi2GetStringStatus)

/* The inner library's functions, looked up once. */
static struct {
    void *handle;
#define SHIM_MEMBER(name) name##TYPE *name;
    SHIM_FUNCTIONS(SHIM_MEMBER)
#undef SHIM_MEMBER
} inner;

static const char *load_error = NULL;
static char load_message[8192];

/* The value of `key=` in the record text, copied into out (empty when absent). */
static void record_value(const char *text, const char *key, char *out, size_t size)
{
    size_t n = strlen(key);
    out[0] = '\0';
    for (const char *line = text; line != NULL && *line != '\0'; ) {
        const char *end = strchr(line, '\n');
        size_t length = end == NULL ? strlen(line) : (size_t)(end - line);
        if (length > n && strncmp(line, key, n) == 0 && line[n] == '=') {
            size_t value = length - n - 1;
            if (value >= size) value = size - 1;
            memcpy(out, line + n + 1, value);
            out[value] = '\0';
            return;
        }
        line = end == NULL ? NULL : end + 1;
    }
}

/* Make the Python C API available to pythonfmu's library (see the top); 0 with load_error set if not. */
static int ensure_python(const char *folder, size_t folder_length)
{
    static int done = 0;
    if (done || dlsym(RTLD_DEFAULT, "Py_IsInitialized") != NULL) return done = 1;
    char path[4096], text[16384] = "", library[4096], home[4096], pythonpath[8192];
    /* <unzipped FMU>/binaries/<platform>/ -> <unzipped FMU>/resources/tethersim_python.txt */
    snprintf(path, sizeof path, "%.*s../../resources/tethersim_python.txt", (int)folder_length, folder);
    FILE *file = fopen(path, "r");
    if (file != NULL) {
        size_t n = fread(text, 1, sizeof text - 1, file);
        text[n] = '\0';
        fclose(file);
    }
    record_value(text, "library", library, sizeof library);
    record_value(text, "home", home, sizeof home);
    record_value(text, "path", pythonpath, sizeof pythonpath);
    const char *v;
    if ((v = getenv("TETHERSIM_PYTHON_LIBRARY")) != NULL && *v) snprintf(library, sizeof library, "%s", v);
    if ((v = getenv("TETHERSIM_PYTHONHOME")) != NULL && *v) snprintf(home, sizeof home, "%s", v);
    if ((v = getenv("TETHERSIM_PYTHONPATH")) != NULL && *v) snprintf(pythonpath, sizeof pythonpath, "%s", v);
    if (library[0] == '\0') {
        snprintf(load_message, sizeof load_message, "tethersim: this host has no Python and the FMU names none "
                 "(%s: %s); set TETHERSIM_PYTHON_LIBRARY to the shared libpython3.x.so of a Python with numpy "
                 "and scipy (and TETHERSIM_PYTHONHOME, TETHERSIM_PYTHONPATH to its prefix and site-packages)",
                 path, file == NULL ? "not found" : "no library= line");
        load_error = load_message;
        return 0;
    }
    if (dlopen(library, RTLD_NOW | RTLD_GLOBAL) == NULL) {
        snprintf(load_message, sizeof load_message, "tethersim: cannot load the Python library %s (%s; recorded "
                 "when the FMU was built, or TETHERSIM_PYTHON_LIBRARY); point TETHERSIM_PYTHON_LIBRARY at the "
                 "shared libpython3.x.so of a Python with numpy and scipy, and TETHERSIM_PYTHONHOME and "
                 "TETHERSIM_PYTHONPATH at its prefix and site-packages", library, dlerror());
        load_error = load_message;
        return 0;
    }
    if (home[0] != '\0' && getenv("PYTHONHOME") == NULL) setenv("PYTHONHOME", home, 1);
    if (pythonpath[0] != '\0') {
        const char *existing = getenv("PYTHONPATH");
        if (existing != NULL && *existing) {
            char joined[16384];
            snprintf(joined, sizeof joined, "%s:%s", pythonpath, existing);
            setenv("PYTHONPATH", joined, 1);
        } else {
            setenv("PYTHONPATH", pythonpath, 1);
        }
    }
    return done = 1;
}

static int load_inner(void)
{
    if (inner.handle != NULL) return 1;
    Dl_info info;
    if (dladdr((void *)&load_inner, &info) == 0 || info.dli_fname == NULL) {
        load_error = "tethersim status shim: cannot find its own path (dladdr)";
        return 0;
    }
    const char *slash = strrchr(info.dli_fname, '/');
    size_t folder = slash == NULL ? 0 : (size_t)(slash - info.dli_fname + 1);
    if (!ensure_python(info.dli_fname, folder)) return 0;
    size_t length = folder + strlen(SHIM_INNER_LIBRARY) + 1;
    char *path = malloc(length);
    if (path == NULL) return 0;
    memcpy(path, info.dli_fname, folder);
    strcpy(path + folder, SHIM_INNER_LIBRARY);
    void *handle = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    free(path);
    if (handle == NULL) {
        load_error = dlerror();
        return 0;
    }
#define SHIM_LOOKUP(name) inner.name = (name##TYPE *)dlsym(handle, #name); \
    if (inner.name == NULL) { load_error = "tethersim status shim: " #name " missing in " SHIM_INNER_LIBRARY; \
                              dlclose(handle); return 0; }
    SHIM_FUNCTIONS(SHIM_LOOKUP)
#undef SHIM_LOOKUP
    inner.handle = handle;
    return 1;
}

/* pythonfmu's library goes when the shim goes (a host's dlclose, or the process's exit), as it did
 * without the shim: its destructors must run while the host's Python is still alive where they used
 * to, or the process aborts at exit (measured: "corrupted double-linked list" after pytest). */
__attribute__((destructor)) static void unload_inner(void)
{
    if (inner.handle != NULL) {
        dlclose(inner.handle);
        inner.handle = NULL;
    }
}

static void shim_logger(fmi2ComponentEnvironment environment, fmi2String instance, fmi2Status status,
                        fmi2String category, fmi2String message, ...)
{
    /* pythonfmu passes each message as the format string with no arguments; it is forwarded the same
     * way, so every host (one that formats the varargs or one that takes the string as it is) sees
     * exactly what pythonfmu alone would have given it. */
    Shim *shim = (Shim *)environment;
    if (status > shim->worst_logged) shim->worst_logged = status;
    if (shim->host.logger == NULL || (status < fmi2Warning && !shim->host_logging)) return;
    shim->host.logger(shim->host.componentEnvironment, instance, status, category, message);
}

static fmi2Status finish(Shim *shim, fmi2Status status)
{
    if (status <= fmi2Warning && shim->worst_logged >= fmi2Error) return shim->worst_logged;
    return status;
}

/* Forward a call on an instance: clear the logged status, call, apply the rule above. */
#define FORWARD(name, ...) do { \
        Shim *shim = (Shim *)c; \
        shim->worst_logged = fmi2OK; \
        return finish(shim, inner.name(shim->inner, __VA_ARGS__)); \
    } while (0)
#define FORWARD0(name) do { \
        Shim *shim = (Shim *)c; \
        shim->worst_logged = fmi2OK; \
        return finish(shim, inner.name(shim->inner)); \
    } while (0)

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean logging)
{
    if (!load_inner()) {
        if (functions != NULL && functions->logger != NULL)
            functions->logger(functions->componentEnvironment, name, fmi2Fatal, "logStatusFatal", "%s",
                              load_error == NULL ? "tethersim status shim: cannot load pythonfmu's library" : load_error);
        return NULL;
    }
    Shim *shim = calloc(1, sizeof *shim);
    if (shim == NULL) return NULL;
    if (functions != NULL) shim->host = *functions;
    shim->mine = shim->host;
    shim->mine.logger = shim_logger;
    shim->mine.componentEnvironment = shim;
    shim->host_logging = logging;
    shim->inner = inner.fmi2Instantiate(name, type, guid, resources, &shim->mine, visible, fmi2True);
    if (shim->inner == NULL) {
        free(shim);
        return NULL;
    }
    return shim;
}

void fmi2FreeInstance(fmi2Component c)
{
    Shim *shim = (Shim *)c;
    if (shim == NULL) return;
    inner.fmi2FreeInstance(shim->inner);
    free(shim);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String categories[])
{
    ((Shim *)c)->host_logging = on;
    FORWARD(fmi2SetDebugLogging, fmi2True, n, categories);   /* the shim filters, see the top */
}
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolerance_defined, fmi2Real tolerance,
                               fmi2Real start, fmi2Boolean stop_defined, fmi2Real stop)
{ FORWARD(fmi2SetupExperiment, tolerance_defined, tolerance, start, stop_defined, stop); }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { FORWARD0(fmi2EnterInitializationMode); }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { FORWARD0(fmi2ExitInitializationMode); }
fmi2Status fmi2Terminate(fmi2Component c) { FORWARD0(fmi2Terminate); }
fmi2Status fmi2Reset(fmi2Component c) { FORWARD0(fmi2Reset); }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[])
{ FORWARD(fmi2GetReal, vr, n, value); }
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer value[])
{ FORWARD(fmi2GetInteger, vr, n, value); }
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean value[])
{ FORWARD(fmi2GetBoolean, vr, n, value); }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String value[])
{ FORWARD(fmi2GetString, vr, n, value); }
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[])
{ FORWARD(fmi2SetReal, vr, n, value); }
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer value[])
{ FORWARD(fmi2SetInteger, vr, n, value); }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean value[])
{ FORWARD(fmi2SetBoolean, vr, n, value); }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String value[])
{ FORWARD(fmi2SetString, vr, n, value); }

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) { FORWARD(fmi2GetFMUstate, state); }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) { FORWARD(fmi2SetFMUstate, state); }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) { FORWARD(fmi2FreeFMUstate, state); }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{ FORWARD(fmi2SerializedFMUstateSize, state, size); }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size)
{ FORWARD(fmi2SerializeFMUstate, state, bytes, size); }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state)
{ FORWARD(fmi2DeSerializeFMUstate, bytes, size, state); }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference unknown[], size_t n_unknown,
                                        const fmi2ValueReference known[], size_t n_known, const fmi2Real dv_known[],
                                        fmi2Real dv_unknown[])
{ FORWARD(fmi2GetDirectionalDerivative, unknown, n_unknown, known, n_known, dv_known, dv_unknown); }

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[])
{ FORWARD(fmi2SetRealInputDerivatives, vr, n, order, value); }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real value[])
{ FORWARD(fmi2GetRealOutputDerivatives, vr, n, order, value); }
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior_state)
{ FORWARD(fmi2DoStep, t, h, no_prior_state); }
fmi2Status fmi2CancelStep(fmi2Component c) { FORWARD0(fmi2CancelStep); }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind kind, fmi2Status *value)
{ FORWARD(fmi2GetStatus, kind, value); }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind kind, fmi2Real *value)
{ FORWARD(fmi2GetRealStatus, kind, value); }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind kind, fmi2Integer *value)
{ FORWARD(fmi2GetIntegerStatus, kind, value); }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind kind, fmi2Boolean *value)
{ FORWARD(fmi2GetBooleanStatus, kind, value); }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind kind, fmi2String *value)
{ FORWARD(fmi2GetStringStatus, kind, value); }
