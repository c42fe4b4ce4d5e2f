/* A C host that couples the vehicle and the cable FMU (the standard connections, held force), twice
 * in one process.
 *
 * usage: tether_pair_host <vehicle dir> <vehicle guid> <cable dir> <cable guid> <step> <n_steps> <rounds>
 *                         <vr tether_x> <vr tether_y> <vr tether_z> <vr end_x> <vr end_y> <vr end_z>
 *                         <vr end_force_x> <vr end_force_y> <vr end_force_z>
 *                         <vr cable_force_x> <vr cable_force_y> <vr cable_force_z> <vr tau_X> <vr x> <vr z>
 *
 * Each round instantiates both FMUs, sets tau_X = 20 N, initialises the cable at the vehicle's tether
 * point, then for each step: vehicle doStep (with the cable force of the last exchange), the tether
 * point to the cable, cable doStep, its force to the vehicle; prints `round <r>: x=... z=... F=...`
 * (%.17g) and frees both. dlopen(RTLD_NOW | RTLD_LOCAL) as the FMI Library and libcosim do.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    va_list args;
    (void)env;
    va_start(args, message);
    fprintf(stderr, "log: %s [%d] %s: ", instance, (int)status, category);
    vfprintf(stderr, message, args);
    fprintf(stderr, "\n");
    va_end(args);
}

typedef struct {
    void *lib;
    fmi2InstantiateTYPE *instantiate;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2DoStepTYPE *step;
    fmi2SetRealTYPE *set;
    fmi2GetRealTYPE *get;
    fmi2TerminateTYPE *terminate;
    fmi2FreeInstanceTYPE *free_instance;
} Fmu;

static int load(Fmu *f, const char *dir, const char *model) {
    char path[4096];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, model);
    f->lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!f->lib) { printf("error: dlopen: %s\n", dlerror()); return 0; }
#define SYM(field, name) f->field = (name##TYPE *)dlsym(f->lib, #name); if (!f->field) { printf("error: %s\n", #name); return 0; }
    SYM(instantiate, fmi2Instantiate) SYM(setup, fmi2SetupExperiment) SYM(enter, fmi2EnterInitializationMode)
    SYM(exit_init, fmi2ExitInitializationMode) SYM(step, fmi2DoStep) SYM(set, fmi2SetReal) SYM(get, fmi2GetReal)
    SYM(terminate, fmi2Terminate) SYM(free_instance, fmi2FreeInstance)
#undef SYM
    return 1;
}

int main(int argc, char **argv) {
    if (argc != 23) { printf("error: usage: see the source\n"); return 2; }
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    Fmu veh, cab;
    if (!load(&veh, argv[1], "UnderwaterVehicle") || !load(&cab, argv[3], "UmbilicalCable")) return 1;
    double h = atof(argv[5]);
    long n = atol(argv[6]), rounds = atol(argv[7]);
    fmi2ValueReference v[15];
    for (int i = 0; i < 15; i++) v[i] = (fmi2ValueReference)strtoul(argv[8 + i], NULL, 10);
    fmi2ValueReference tether[3] = {v[0], v[1], v[2]}, end[3] = {v[3], v[4], v[5]};
    fmi2ValueReference end_force[3] = {v[6], v[7], v[8]}, cable_force[3] = {v[9], v[10], v[11]};
    fmi2ValueReference tau = v[12], xz[2] = {v[13], v[14]};
    char uri_v[4200], uri_c[4200];
    snprintf(uri_v, sizeof uri_v, "file://%s/resources", argv[1]);
    snprintf(uri_c, sizeof uri_c, "file://%s/resources", argv[3]);
    for (long r = 0; r < rounds; r++) {
        fmi2Component a = veh.instantiate("vehicle", fmi2CoSimulation, argv[2], uri_v, &callbacks, fmi2False, fmi2False);
        fmi2Component b = cab.instantiate("cable", fmi2CoSimulation, argv[4], uri_c, &callbacks, fmi2False, fmi2False);
        if (!a || !b) { printf("error: fmi2Instantiate returned NULL\n"); return 1; }
        double thrust = 20.0, p[3], f[3], xzv[2];
        veh.setup(a, fmi2False, 0.0, 0.0, fmi2False, 0.0);
        cab.setup(b, fmi2False, 0.0, 0.0, fmi2False, 0.0);
        veh.enter(a); cab.enter(b);
        veh.set(a, &tau, 1, &thrust);
        veh.get(a, tether, 3, p); cab.set(b, end, 3, p);
        cab.get(b, end_force, 3, f); veh.set(a, cable_force, 3, f);
        if (veh.exit_init(a) != fmi2OK || cab.exit_init(b) != fmi2OK) { printf("error: exit init\n"); return 1; }
        for (long k = 0; k < n; k++) {
            double t = k * h;
            if (veh.step(a, t, h, fmi2True) != fmi2OK) { printf("error: vehicle doStep\n"); return 1; }
            veh.get(a, tether, 3, p); cab.set(b, end, 3, p);
            if (cab.step(b, t, h, fmi2True) != fmi2OK) { printf("error: cable doStep\n"); return 1; }
            cab.get(b, end_force, 3, f); veh.set(a, cable_force, 3, f);
        }
        veh.get(a, xz, 2, xzv);
        printf("round %ld: x=%.17g z=%.17g F=%.17g\n", r, xzv[0], xzv[1], f[0]);
        veh.terminate(a); cab.terminate(b);
        veh.free_instance(a); cab.free_instance(b);
    }
    return 0;
}
