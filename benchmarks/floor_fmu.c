/* A no-op FMI 2.0 co-simulation FMU in C (benchmarks/bench_loop.py): the floor of a container of eight
 * FMUs wired like the project's loop.  Real inputs vr 0..7, Real outputs vr 8..23; doStep sets
 * y[i] = u[i % 8] + h (something the compiler cannot drop).  No globals: every instance is independent. */
#include <stddef.h>
#include <string.h>

#include "fmi2Functions.h"

#define NU 8
#define NY 16

typedef struct {
    double u[NU], y[NY];
    fmi2CallbackFunctions cb;
} Floor;

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String uri,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    (void)name; (void)type; (void)guid; (void)uri; (void)visible; (void)logging;
    if (!cb || !cb->allocateMemory || !cb->freeMemory) return NULL;
    Floor *f = cb->allocateMemory(1, sizeof *f);
    if (f) {
        memset(f, 0, sizeof *f);
        f->cb = *cb;
    }
    return f;
}

void fmi2FreeInstance(fmi2Component c) {
    Floor *f = c;
    if (f) f->cb.freeMemory(f);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {
    (void)c; (void)on; (void)n; (void)cat;
    return fmi2OK;
}
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol_defined, fmi2Real tol, fmi2Real t0,
                               fmi2Boolean stop_defined, fmi2Real stop) {
    (void)c; (void)tol_defined; (void)tol; (void)t0; (void)stop_defined; (void)stop;
    return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) {
    Floor *f = c;
    memset(f->u, 0, sizeof f->u);
    memset(f->y, 0, sizeof f->y);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Floor *f = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] < NU) v[i] = f->u[vr[i]];
        else if (vr[i] < NU + NY) v[i] = f->y[vr[i] - NU];
        else return fmi2Error;
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Floor *f = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= NU) return fmi2Error;
        f->u[vr[i]] = v[i];
    }
    return fmi2OK;
}
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior) {
    Floor *f = c;
    (void)t; (void)no_prior;
    for (int i = 0; i < NY; i++) f->y[i] = f->u[i % NU] + h;
    return fmi2OK;
}

/* the rest of the FMI 2.0 CS interface: nothing of it is used */
#define REFUSE(...) { (void)c; return fmi2Error; }
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[])
    { (void)vr; (void)n; (void)v; REFUSE() }
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[])
    { (void)vr; (void)n; (void)v; REFUSE() }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[])
    { (void)vr; (void)n; (void)v; REFUSE() }
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[])
    { (void)vr; (void)n; (void)v; REFUSE() }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[])
    { (void)vr; (void)n; (void)v; REFUSE() }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[])
    { (void)vr; (void)n; (void)v; REFUSE() }
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)s; REFUSE() }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { (void)s; REFUSE() }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)s; REFUSE() }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) { (void)s; (void)n; REFUSE() }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n)
    { (void)s; (void)b; (void)n; REFUSE() }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s)
    { (void)b; (void)n; (void)s; REFUSE() }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[])
    { (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz; REFUSE() }
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real v[])
    { (void)vr; (void)n; (void)order; (void)v; REFUSE() }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real v[])
    { (void)vr; (void)n; (void)order; (void)v; REFUSE() }
fmi2Status fmi2CancelStep(fmi2Component c) { REFUSE() }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) { (void)k; (void)v; REFUSE() }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) { (void)k; (void)v; REFUSE() }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) { (void)k; (void)v; REFUSE() }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) { (void)k; (void)v; REFUSE() }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) { (void)k; (void)v; REFUSE() }
