/* A minimal plain C FMI 2.0 co-simulation host that times a run of one FMU (benchmarks/bench_loop.py).
 *
 *   loop_host <extracted FMU folder> <modelIdentifier> <guid> <steps> <h> [<output vr> ...]
 *
 * dlopen binaries/linux64/<modelIdentifier>.so, instantiate (resources as file:///...), setup,
 * initialize, then <steps> times: doStep(t0 + k h, h) and one fmi2GetReal of the given outputs (what
 * a host that records does).  Prints "steps <n> wall_s <s> ns_per_step <ns> x_real_time <x> init_s <s>
 * cpu_s <s> last <y...>" (wall and CPU time of the steps).
 * No Python in its process (unless an embedded FMU brings it: then LD_PRELOAD libpython).
 * Exit code: 0 done, 1 usage or load error, 2 an FMI call failed (its status is printed). */
#define _XOPEN_SOURCE 700
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "fmi2Functions.h"

#define MAX_VRS 64

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    va_list ap;
    (void)env;
    fprintf(stderr, "log %s %d %s: ", name ? name : "?", (int)status, category ? category : "");
    va_start(ap, message);
    vfprintf(stderr, message, ap);
    va_end(ap);
    fputc('\n', stderr);
}

static void *sym(void *lib, const char *name) {
    void *f = dlsym(lib, name);
    if (!f) fprintf(stderr, "loop_host: %s not found\n", name);
    return f;
}

static double clock_s(clockid_t id) {
    struct timespec ts;
    clock_gettime(id, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static double now(void) { return clock_s(CLOCK_MONOTONIC); }

/* CPU time of this process: on a shared machine the wall time counts the other processes' turns */
static double cpu(void) { return clock_s(CLOCK_PROCESS_CPUTIME_ID); }

int main(int argc, char **argv) {
    char path[8400], uri[8400], real_dir[4096];
    if (argc < 6) {
        fprintf(stderr, "usage: loop_host <extracted FMU folder> <modelIdentifier> <guid> <steps> <h> [vr ...]\n");
        return 1;
    }
    if (!realpath(argv[1], real_dir)) {
        perror(argv[1]);
        return 1;
    }
    long steps = strtol(argv[4], NULL, 10);
    double h = strtod(argv[5], NULL);
    size_t nvr = (size_t)(argc - 6);
    if (nvr > MAX_VRS) nvr = MAX_VRS;
    fmi2ValueReference vrs[MAX_VRS];
    fmi2Real values[MAX_VRS];
    for (size_t i = 0; i < nvr; i++) vrs[i] = (fmi2ValueReference)strtoul(argv[6 + i], NULL, 10);

    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", real_dir, argv[2]);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "loop_host: %s\n", dlerror());
        return 1;
    }
    fmi2InstantiateTYPE *instantiate = (fmi2InstantiateTYPE *)sym(lib, "fmi2Instantiate");
    fmi2SetupExperimentTYPE *setup = (fmi2SetupExperimentTYPE *)sym(lib, "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE *enter = (fmi2EnterInitializationModeTYPE *)sym(lib, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *leave = (fmi2ExitInitializationModeTYPE *)sym(lib, "fmi2ExitInitializationMode");
    fmi2DoStepTYPE *do_step = (fmi2DoStepTYPE *)sym(lib, "fmi2DoStep");
    fmi2GetRealTYPE *get_real = (fmi2GetRealTYPE *)sym(lib, "fmi2GetReal");
    fmi2TerminateTYPE *terminate = (fmi2TerminateTYPE *)sym(lib, "fmi2Terminate");
    fmi2FreeInstanceTYPE *free_instance = (fmi2FreeInstanceTYPE *)sym(lib, "fmi2FreeInstance");
    if (!instantiate || !setup || !enter || !leave || !do_step || !get_real || !terminate || !free_instance) return 1;

    static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    snprintf(uri, sizeof uri, "file://%s/resources", real_dir);
    double t_load = now();
    fmi2Component c = instantiate("loop", fmi2CoSimulation, argv[3], uri, &callbacks, fmi2False, fmi2False);
    if (!c) {
        fprintf(stderr, "loop_host: fmi2Instantiate returned NULL\n");
        return 2;
    }
    fmi2Status s = setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
    if (s <= fmi2Warning) s = enter(c);
    if (s <= fmi2Warning) s = leave(c);
    if (s > fmi2Warning) {
        fprintf(stderr, "loop_host: initialization: status %d\n", (int)s);
        return 2;
    }
    double t0 = now(), c0 = cpu();
    long k = 0;
    for (; k < steps; k++) {
        s = do_step(c, 0.0 + (double)k * h, h, fmi2True);
        if (s > fmi2Warning) break;
        if (nvr && get_real(c, vrs, nvr, values) > fmi2Warning) break;
    }
    double wall = now() - t0, cpu_s = cpu() - c0;
    printf("steps %ld wall_s %.6f ns_per_step %.1f x_real_time %.1f init_s %.6f cpu_s %.6f last", k, wall,
           k ? 1e9 * wall / (double)k : 0.0, wall > 0 ? (double)k * h / wall : 0.0, t0 - t_load, cpu_s);
    for (size_t i = 0; i < nvr; i++) printf(" %.17g", values[i]);
    printf("\n");
    fflush(stdout);
    if (k < steps) {
        fprintf(stderr, "loop_host: doStep %ld: status %d\n", k, (int)s);
        _exit(2);
    }
    terminate(c);
    free_instance(c);
    /* a pythonfmu FMU's library destructor aborts at exit (docs: fmi-facts): leave without it */
    _exit(0);
}
