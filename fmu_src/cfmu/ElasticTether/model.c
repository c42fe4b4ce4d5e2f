/* ElasticTether: an elastic-spring tether in C (FMI 2.0 co-simulation) with the UmbilicalCable
   interface of design.md section 2, a stand-in built by another tool chain than pythonfmu.

   Model: no mass, no weight, no drag; a spring of stiffness k = EA / length between the top end and
   the vehicle end that pulls only when stretched. With d = end - top [m, NED]:
       end_force = -k (|d| - length)+ d / |d|      [N], force ON the vehicle end
       top_force = -end_force                      [N], force ON the top end
   end_tension = top_tension = k (|d| - length)+; solver_residual = solver_iterations = 0.
   The velocity and current inputs are accepted and unused. Outputs follow the inputs at once (direct
   feedthrough, as declared in modelDescription.xml); doStep refuses non-finite inputs with Discard.
   Equations: tether.h (shared with the FMI 3.0 build ElasticTether3); value references: config.h. Compiled by tethersim/fmus/cbuild.py against fmpy's FMI headers. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"
#include "config.h"
#include "tether.h"

typedef struct {
    fmi2CallbackFunctions cb;
    char *name;
    fmi2Boolean logging;
    fmi2Real time;
    State s;
} Instance;

static void logf_(Instance *c, fmi2Status status, const char *category, const char *message) {
    if (c->logging && c->cb.logger) c->cb.logger(c->cb.componentEnvironment, c->name, status, category, message);
}

static const fmi2Real START[N_REALS] = START_VALUES;

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean loggingOn) {
    if (type != fmi2CoSimulation || guid == NULL || strcmp(guid, MODEL_GUID) != 0) return NULL;
    Instance *c = (Instance *)calloc(1, sizeof(Instance));
    if (c == NULL) return NULL;
    c->cb = *cb;
    c->name = (char *)calloc(strlen(name) + 1, 1);
    if (c->name == NULL) { free(c); return NULL; }
    strcpy(c->name, name);
    c->logging = loggingOn;
    memcpy(c->s.v, START, sizeof(START));
    evaluate(&c->s);
    return c;
}

void fmi2FreeInstance(fmi2Component c) {
    if (c == NULL) return;
    free(((Instance *)c)->name);
    free(c);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {
    ((Instance *)c)->logging = on;
    return fmi2OK;
}
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real start,
                               fmi2Boolean stopDef, fmi2Real stop) {
    ((Instance *)c)->time = start;
    return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) {
    Instance *s = (Instance *)c;
    memcpy(s->s.v, START, sizeof(START));
    evaluate(&s->s);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    Instance *s = (Instance *)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= N_REALS) { logf_(s, fmi2Error, "logStatusError", "getReal: unknown value reference"); return fmi2Error; }
        value[i] = s->s.v[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    Instance *s = (Instance *)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= N_REALS || (vr[i] >= FIRST_OUTPUT && vr[i] <= LAST_OUTPUT)) {
            logf_(s, fmi2Error, "logStatusError", "setReal: not an input or parameter");
            return fmi2Error;
        }
        s->s.v[vr[i]] = value[i];
    }
    if (!(s->s.v[VR_LENGTH] > 0.0) || !(s->s.v[VR_EA] >= 0.0)) {
        logf_(s, fmi2Error, "logStatusError", "length must be > 0 and EA >= 0");
        return fmi2Error;
    }
    evaluate(&s->s);
    return fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Instance *s = (Instance *)c;
    for (int i = 0; i < FIRST_OUTPUT; i++) {
        if (!isfinite(s->s.v[i])) {
            logf_(s, fmi2Discard, "logStatusDiscard", "doStep refused: an input is not finite");
            return fmi2Discard;
        }
    }
    evaluate(&s->s);
    s->time = t + h;
    return fmi2OK;
}

/* FMU state: the whole value array (get/set and serialize). */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    Instance *s = (Instance *)c;
    if (*state == NULL) *state = calloc(1, sizeof(State));
    if (*state == NULL) return fmi2Error;
    memcpy(*state, &s->s, sizeof(State));
    return fmi2OK;
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    memcpy(&((Instance *)c)->s, state, sizeof(State));
    return fmi2OK;
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    free(*state);
    *state = NULL;
    return fmi2OK;
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    *size = sizeof(State);
    return fmi2OK;
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    if (size < sizeof(State)) return fmi2Error;
    memcpy(bytes, state, sizeof(State));
    return fmi2OK;
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
    if (size != sizeof(State)) return fmi2Error;
    *state = calloc(1, sizeof(State));
    if (*state == NULL) return fmi2Error;
    memcpy(*state, bytes, sizeof(State));
    return fmi2OK;
}

/* Not supported (declared so in modelDescription.xml). */
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real du[], fmi2Real dz[]) { return fmi2Error; }
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[]) { return fmi2Error; }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real value[]) { return fmi2Error; }
fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) { return fmi2Discard; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    if (s == fmi2LastSuccessfulTime) { *value = ((Instance *)c)->time; return fmi2OK; }
    return fmi2Discard;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) { return fmi2Discard; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) { return fmi2Discard; }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) { return fmi2Discard; }
