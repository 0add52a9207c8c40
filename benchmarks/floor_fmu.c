/* A no-op FMI 2.0 co-simulation FMU in C (benchmarks/bench_loop.py): what a host pays per call before
 * any model runs.  NVARS values (compile with -DNVARS=n, value references 0..n-1, Real, Integer or
 * Boolean alike, so one binary serves any modelDescription with that many variables: the bench pairs
 * it with a minimal one and with the loop FMU's own); set stores, get reads, doStep advances its time.
 * No globals: every instance is independent. */
#include <stddef.h>
#include <string.h>

#include "fmi2Functions.h"

#ifndef NVARS
#define NVARS 1
#endif

typedef struct {
    double v[NVARS], t, last_h;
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
    Floor *f = c;
    (void)tol_defined; (void)tol; (void)stop_defined; (void)stop;
    f->t = t0;
    return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) {
    Floor *f = c;
    memset(f->v, 0, sizeof f->v);
    f->t = 0.0;
    return fmi2OK;
}

#define GET(TYPE, NAME, CONVERT) \
    fmi2Status NAME(fmi2Component c, const fmi2ValueReference vr[], size_t n, TYPE v[]) { \
        Floor *f = c; \
        for (size_t i = 0; i < n; i++) { \
            if (vr[i] >= NVARS) return fmi2Error; \
            v[i] = CONVERT(f->v[vr[i]]); \
        } \
        return fmi2OK; \
    }
#define SET(TYPE, NAME) \
    fmi2Status NAME(fmi2Component c, const fmi2ValueReference vr[], size_t n, const TYPE v[]) { \
        Floor *f = c; \
        for (size_t i = 0; i < n; i++) { \
            if (vr[i] >= NVARS) return fmi2Error; \
            f->v[vr[i]] = (double)v[i]; \
        } \
        return fmi2OK; \
    }
#define AS_REAL(x) (x)
#define AS_INT(x) ((fmi2Integer)(x))
GET(fmi2Real, fmi2GetReal, AS_REAL)
GET(fmi2Integer, fmi2GetInteger, AS_INT)
GET(fmi2Boolean, fmi2GetBoolean, AS_INT)
SET(fmi2Real, fmi2SetReal)
SET(fmi2Integer, fmi2SetInteger)
SET(fmi2Boolean, fmi2SetBoolean)

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior) {
    Floor *f = c;
    (void)no_prior;
    f->t = t + h;
    f->last_h = h;
    return fmi2OK;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) {
    Floor *f = c;
    (void)k;
    *v = f->t;
    return fmi2OK;
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) {
    (void)c; (void)k;
    *v = fmi2False;
    return fmi2OK;
}

/* the rest of the FMI 2.0 CS interface: nothing of it is used */
#define REFUSE(...) { (void)c; return fmi2Error; }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[])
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
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) { (void)k; (void)v; REFUSE() }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) { (void)k; (void)v; REFUSE() }
