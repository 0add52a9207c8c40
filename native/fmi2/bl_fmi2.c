/* The FMI 2.0 face of the bilateral native edition: the FMI 2.0 co-simulation API over the
 * neutral core (native/core/bl_core.h), as Reference-FMUs' fmi2Functions.c sits over their model
 * code.  What is FMI 2.0's is here: the callbacks (the host's allocator and its printf-style
 * logger), the resource location as a file: URI, the FMI 2.0 types (fmi2Real, fmi2Integer for
 * Integer and Enumeration variables, fmi2Boolean), the status getters, and the names of the FMI
 * 2.0 functions and states in every message the core writes for this face. */
#include <ctype.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"
#include "bl_core.h"

extern const BLModel bl_model;

/* the FMI 2.0 name of each call of the core's calling-sequence table */
static const char *const CALLS[BL_N_CALLS] = {
    [BL_C_SET_DEBUG_LOGGING] = "setDebugLogging",
    [BL_C_FREE_INSTANCE] = "freeInstance",
    [BL_C_SETUP_EXPERIMENT] = "setupExperiment",
    [BL_C_ENTER_INIT] = "enterInitializationMode",
    [BL_C_EXIT_INIT] = "exitInitializationMode",
    [BL_C_TERMINATE] = "terminate",
    [BL_C_RESET] = "reset",
    [BL_C_GET] = "getReal", /* the getters and setters give their own names */
    [BL_C_SET] = "setReal",
    [BL_C_GET_STATE] = "getFMUstate",
    [BL_C_SET_STATE] = "setFMUstate",
    [BL_C_FREE_STATE] = "freeFMUstate",
    [BL_C_STATE_SIZE] = "serializedFMUstateSize",
    [BL_C_SERIALIZE] = "serializeFMUstate",
    [BL_C_DESERIALIZE] = "deSerializeFMUstate",
    [BL_C_DIRECTIONAL] = "getDirectionalDerivative",
    [BL_C_SET_INPUT_DER] = "setRealInputDerivatives",
    [BL_C_GET_OUTPUT_DER] = "getRealOutputDerivatives",
    [BL_C_DO_STEP] = "doStep",
    [BL_C_CANCEL_STEP] = "cancelStep",
    [BL_C_GET_STATUS] = "getStatus",
};

/* the FMI 2.0 co-simulation states (section 4.2.4), by the core's modes */
static const char *const MODES[BL_N_MODES] = {
    "startAndEnd", "instantiated", "initializationMode", "stepComplete", "stepInProgress",
    "stepFailed", "stepCanceled", "terminated", "error"};

/* the host's logger, kept in the instance */
typedef struct {
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment env;
} Host;

/* the host treats the message as a printf format: every '%' doubled */
static void log_fmi2(const void *host, const char *instance, int status, const char *category, const char *text) {
    const Host *h = (const Host *)host;
    char out[2048];
    size_t j = 0;
    for (const char *p = text; *p && j + 2 < sizeof out; p++) {
        if (*p == '%') out[j++] = '%';
        out[j++] = *p;
    }
    out[j] = '\0';
    h->logger(h->env, instance, (fmi2Status)status, category, out);
}

static const BLFace FACE = {CALLS, MODES, "fmi2Instantiate", "FMUstate", log_fmi2};

#define INSTANCE(comp) \
    BLInstance *c = bl_core_instance(comp); \
    if (!c) return fmi2Error

/* --------------------------------------------------------------------- the resource location */
static int hexval(int ch) {
    if (ch >= '0' && ch <= '9') return ch - '0';
    if (ch >= 'a' && ch <= 'f') return ch - 'a' + 10;
    if (ch >= 'A' && ch <= 'F') return ch - 'A' + 10;
    return -1;
}

/* The folder of a `file:` URI (RFC 8089): file:///abs, file:/abs, file://localhost/abs, with
 * percent-encoding; on Windows also file:///C:/dir.  0 and a reason if it is not usable. */
static int resource_folder(const char *uri, char *path, size_t len, char *why, size_t why_len) {
    const char *p;
    size_t j = 0;
    if (!uri || !*uri) {
        bl_core_text(why, why_len, "fmuResourceLocation is %s; a file: URI of the FMU's resources folder is required",
                 uri ? "empty" : "NULL");
        return 0;
    }
    if (strlen(uri) < 5 || (strncmp(uri, "file:", 5) != 0 && strncmp(uri, "FILE:", 5) != 0)) {
        bl_core_text(why, why_len, "fmuResourceLocation '%.400s' is not a file: URI", uri);
        return 0;
    }
    p = uri + 5;
    if (p[0] == '/' && p[1] == '/') { /* an authority: empty or localhost */
        const char *host = p + 2, *end = strchr(host, '/');
        size_t n = end ? (size_t)(end - host) : strlen(host);
        if (!end || (n != 0 && !(n == 9 && strncmp(host, "localhost", 9) == 0))) {
            bl_core_text(why, why_len, "fmuResourceLocation '%.400s': only a local file: URI (no host, or localhost) "
                                   "with an absolute path can be used", uri);
            return 0;
        }
        p = end;
    }
    if (*p != '/') {
        bl_core_text(why, why_len, "fmuResourceLocation '%.400s' has no absolute path", uri);
        return 0;
    }
    for (; *p && *p != '?' && *p != '#'; p++) {
        int ch = (unsigned char)*p;
        if (ch == '%') {
            int hi = hexval(p[1]), lo = hi < 0 ? -1 : hexval(p[2]);
            if (lo < 0 || (hi == 0 && lo == 0)) {
                bl_core_text(why, why_len, "fmuResourceLocation '%.400s' has a bad percent-encoding", uri);
                return 0;
            }
            ch = hi * 16 + lo;
            p += 2;
        }
        if (j + 1 >= len) {
            bl_core_text(why, why_len, "fmuResourceLocation is too long");
            return 0;
        }
        path[j++] = (char)ch;
    }
    path[j] = '\0';
#ifdef _WIN32
    if (j >= 3 && path[0] == '/' && isalpha((unsigned char)path[1]) && path[2] == ':') memmove(path, path + 1, j);
#endif
    if (!bl_core_folder(path, "/")) {
        bl_core_text(why, why_len, "fmuResourceLocation '%.400s': the folder %.400s does not exist", uri, path);
        return 0;
    }
    return 1;
}

/* ------------------------------------------------------------------------------ instantiation */
FMI2_Export const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
FMI2_Export const char *fmi2GetVersion(void) { return fmi2Version; }

FMI2_Export fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t n,
                                           const fmi2String categories[]) {
    INSTANCE(comp);
    return (fmi2Status)bl_core_set_debug_logging(c, loggingOn, n, categories);
}

FMI2_Export fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                          fmi2String fmuResourceLocation,
                                          const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                                          fmi2Boolean loggingOn) {
    const BLModel *m = &bl_model;
    char why[768], msg[768 + 64], path[4096];
    const char *name = (instanceName && *instanceName) ? instanceName : "?";
    Host host;
    BLHost h;
    (void)visible;
    if (!functions || !functions->logger) return NULL; /* nobody to tell why */
    host.logger = functions->logger;
    host.env = functions->componentEnvironment;
#define REFUSE(...) do { \
        bl_core_text(msg, sizeof msg, __VA_ARGS__); \
        log_fmi2(&host, name, BL_ERROR, bl_core_category(BL_ERROR), msg); \
        return NULL; \
    } while (0)
    if (!functions->allocateMemory || !functions->freeMemory)
        REFUSE("fmi2Instantiate: the callbacks allocateMemory and freeMemory are required");
    if (!instanceName || !*instanceName) REFUSE("fmi2Instantiate: instanceName must not be NULL or empty");
    if (fmuType != fmi2CoSimulation) REFUSE("fmi2Instantiate: %s is a co-simulation FMU only", m->model_name);
    if (!fmuGUID || strcmp(fmuGUID, m->guid) != 0)
        REFUSE("fmi2Instantiate: GUID %.100s does not match this FMU's %s", fmuGUID ? fmuGUID : "(NULL)", m->guid);
    if (!resource_folder(fmuResourceLocation, path, sizeof path, why, sizeof why))
        REFUSE("fmi2Instantiate: %s", why);
#undef REFUSE
    h.allocate = functions->allocateMemory;
    h.release = functions->freeMemory;
    h.data = &host;
    h.size = sizeof host;
    return bl_core_instantiate(m, &FACE, &h, instanceName, path, loggingOn);
}

FMI2_Export void fmi2FreeInstance(fmi2Component comp) {
    BLInstance *c = bl_core_instance(comp);
    if (c) bl_core_free(c);
}

/* ------------------------------------------------------------------------- the run's phases */
FMI2_Export fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                                           fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    INSTANCE(comp);
    (void)toleranceDefined, (void)tolerance;
    return (fmi2Status)bl_core_setup_experiment(c, startTime, stopTimeDefined, stopTime);
}

FMI2_Export fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
    INSTANCE(comp);
    return (fmi2Status)bl_core_enter_init(c);
}

FMI2_Export fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    INSTANCE(comp);
    return (fmi2Status)bl_core_exit_init(c);
}

FMI2_Export fmi2Status fmi2Terminate(fmi2Component comp) {
    INSTANCE(comp);
    return (fmi2Status)bl_core_terminate(c);
}

FMI2_Export fmi2Status fmi2Reset(fmi2Component comp) {
    INSTANCE(comp);
    return (fmi2Status)bl_core_reset(c);
}

FMI2_Export fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real t, fmi2Real h, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    INSTANCE(comp);
    (void)noSetFMUStatePriorToCurrentPoint;
    return (fmi2Status)bl_core_do_step(c, t, h);
}

FMI2_Export fmi2Status fmi2CancelStep(fmi2Component comp) {
    INSTANCE(comp);
    bl_core_allowed(c, BL_C_CANCEL_STEP, NULL); /* doStep never returns fmi2Pending: never allowed */
    return fmi2Error;
}

/* ---------------------------------------------------------------------------- value access */
/* the FMI 2.0 type of each declared type (Integer and Enumeration share fmi2GetInteger/fmi2SetInteger) */
static const char *const TYPES[] = {[BL_REAL] = "Real", [BL_INTEGER] = "Integer", [BL_BOOLEAN] = "Boolean",
                                    [BL_STRING] = "String", [BL_ENUMERATION] = "Integer"};

/* 0 if every value reference can be read as `type`; else the error is logged */
static int check_refs(BLInstance *c, const char *call, const fmi2ValueReference vr[], size_t nvr,
                      const void *values, int type) {
    const BLModel *m = &bl_model;
    if (nvr == 0) return 0;
    if (!vr || !values) {
        bl_log(c, BL_ERROR, "%s: %s is NULL", call, !vr ? "vr" : "value");
        return 1;
    }
    for (size_t i = 0; i < nvr; i++) {
        int t = vr[i] < m->nvars ? m->vars[vr[i]].type : -1;
        if (t == BL_ENUMERATION) t = BL_INTEGER;
        if (t != type) {
            bl_log(c, BL_ERROR, "%s: value reference %u is not a%s %s variable", call, (unsigned)vr[i],
                   type == BL_INTEGER ? "n" : "", TYPES[type]);
            return 1;
        }
    }
    return 0;
}

#define GET_VALUES(TYPE, CALL, CONVERT) \
    INSTANCE(comp); \
    const double *v = bl_core_values(c); \
    if (!bl_core_ready_to_get(c, CALL) || check_refs(c, CALL, vr, nvr, value, TYPE)) return fmi2Error; \
    for (size_t i = 0; i < nvr; i++) value[i] = CONVERT; \
    return fmi2OK;

FMI2_Export fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    GET_VALUES(BL_REAL, "getReal", v[vr[i]])
}

FMI2_Export fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                      fmi2Integer value[]) {
    GET_VALUES(BL_INTEGER, "getInteger", (fmi2Integer)v[vr[i]])
}

FMI2_Export fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                      fmi2Boolean value[]) {
    GET_VALUES(BL_BOOLEAN, "getBoolean", v[vr[i]] != 0.0 ? fmi2True : fmi2False)
}

FMI2_Export fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                     fmi2String value[]) {
    INSTANCE(comp);
    /* the project's models declare no String variables: every reference is refused */
    if (!bl_core_ready_to_get(c, "getString") || check_refs(c, "getString", vr, nvr, value, BL_STRING))
        return fmi2Error;
    return fmi2OK;
}

#define SET_VALUES(TYPE, CALL, CONVERT) \
    INSTANCE(comp); \
    int ok = 1; \
    if (!bl_core_allowed(c, BL_C_SET, CALL) || check_refs(c, CALL, vr, nvr, value, TYPE)) return fmi2Error; \
    for (size_t i = 0; i < nvr; i++) ok &= bl_core_set(c, vr[i], CONVERT); \
    return ok ? fmi2OK : fmi2Error;

FMI2_Export fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                   const fmi2Real value[]) {
    SET_VALUES(BL_REAL, "setReal", value[i])
}

FMI2_Export fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                      const fmi2Integer value[]) {
    SET_VALUES(BL_INTEGER, "setInteger", (double)value[i])
}

FMI2_Export fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                      const fmi2Boolean value[]) {
    SET_VALUES(BL_BOOLEAN, "setBoolean", value[i] ? 1.0 : 0.0)
}

FMI2_Export fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                     const fmi2String value[]) {
    INSTANCE(comp);
    if (!bl_core_allowed(c, BL_C_SET, "setString") || check_refs(c, "setString", vr, nvr, value, BL_STRING))
        return fmi2Error;
    return fmi2OK;
}

/* ------------------------------------------------------------------------------- FMU state */
FMI2_Export fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate) {
    INSTANCE(comp);
    return (fmi2Status)bl_core_get_state(c, FMUstate);
}

FMI2_Export fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate FMUstate) {
    INSTANCE(comp);
    return (fmi2Status)bl_core_set_state(c, FMUstate);
}

FMI2_Export fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate) {
    INSTANCE(comp);
    return (fmi2Status)bl_core_free_state(c, FMUstate);
}

FMI2_Export fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate FMUstate, size_t *size) {
    INSTANCE(comp);
    return (fmi2Status)bl_core_state_size(c, FMUstate, size);
}

FMI2_Export fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate FMUstate, fmi2Byte bytes[],
                                             size_t size) {
    INSTANCE(comp);
    return (fmi2Status)bl_core_serialize(c, FMUstate, (unsigned char *)bytes, size);
}

FMI2_Export fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte bytes[], size_t size,
                                               fmi2FMUstate *FMUstate) {
    INSTANCE(comp);
    return (fmi2Status)bl_core_deserialize(c, (const unsigned char *)bytes, size, FMUstate);
}

/* ----------------------------------------------------------- what this FMU does not provide */
FMI2_Export fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference vUnknown_ref[],
                                                    size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                                    size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    INSTANCE(comp);
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    return (fmi2Status)bl_core_refuse(c, BL_C_DIRECTIONAL, "not provided (providesDirectionalDerivative = false)");
}

FMI2_Export fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                                   const fmi2Integer order[], const fmi2Real value[]) {
    INSTANCE(comp);
    (void)vr, (void)nvr, (void)order, (void)value;
    return (fmi2Status)bl_core_refuse(c, BL_C_SET_INPUT_DER,
                                      "this FMU does not interpolate inputs (canInterpolateInputs = false)");
}

FMI2_Export fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                                    const fmi2Integer order[], fmi2Real value[]) {
    INSTANCE(comp);
    (void)vr, (void)nvr, (void)order, (void)value;
    return (fmi2Status)bl_core_refuse(c, BL_C_GET_OUTPUT_DER, "not provided (maxOutputDerivativeOrder = 0)");
}

/* ------------------------------------------------------------------------------ the statuses */
/* The status getters, one per type of value (FMI 2.0 section 4.2.3): each type has at most one status
 * kind, which this one function answers. */
typedef enum { ST_STATUS, ST_REAL, ST_INTEGER, ST_BOOLEAN, ST_STRING } StatusType;

static const struct {
    const char *call, *type;
    int kind; /* the one fmi2StatusKind of this type, or -1: none is defined */
    const char *kind_name;
} STATUS_GETTERS[] = {
    [ST_STATUS] = {"getStatus", "fmi2Status", fmi2DoStepStatus, "fmi2DoStepStatus"},
    [ST_REAL] = {"getRealStatus", "fmi2Real", fmi2LastSuccessfulTime, "fmi2LastSuccessfulTime"},
    [ST_INTEGER] = {"getIntegerStatus", "fmi2Integer", -1, NULL},
    [ST_BOOLEAN] = {"getBooleanStatus", "fmi2Boolean", fmi2Terminated, "fmi2Terminated"},
    [ST_STRING] = {"getStringStatus", "fmi2String", fmi2PendingStatus, "fmi2PendingStatus"},
};

static fmi2Status get_status(fmi2Component comp, StatusType type, fmi2StatusKind s, void *value) {
    const char *call = STATUS_GETTERS[type].call;
    int failed;
    INSTANCE(comp);
    if (!bl_core_allowed(c, BL_C_GET_STATUS, NULL)) return fmi2Error;
    if (!value) {
        bl_log(c, BL_ERROR, "%s: value is NULL", call);
        return fmi2Error;
    }
    if (STATUS_GETTERS[type].kind < 0) {
        bl_log(c, BL_ERROR, "%s: no status kind of type %s is defined", call, STATUS_GETTERS[type].type);
        return fmi2Error;
    }
    if ((int)s != STATUS_GETTERS[type].kind) {
        bl_log(c, BL_ERROR, "%s: only %s is a status kind of type %s", call, STATUS_GETTERS[type].kind_name,
               STATUS_GETTERS[type].type);
        return fmi2Error;
    }
    failed = bl_core_step_failed(c);
    switch (type) {
    case ST_STATUS: *(fmi2Status *)value = failed ? fmi2Discard : fmi2OK; break;
    case ST_REAL: *(fmi2Real *)value = bl_core_time(c); break;
    /* a refused step ends the run (as the pythonfmu edition says) */
    case ST_BOOLEAN: *(fmi2Boolean *)value = failed ? fmi2True : fmi2False; break;
    case ST_STRING: *(fmi2String *)value = ""; break;
    case ST_INTEGER: break;
    }
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value) {
    return get_status(comp, ST_STATUS, s, value);
}

FMI2_Export fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value) {
    return get_status(comp, ST_REAL, s, value);
}

FMI2_Export fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Integer *value) {
    return get_status(comp, ST_INTEGER, s, value);
}

FMI2_Export fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *value) {
    return get_status(comp, ST_BOOLEAN, s, value);
}

FMI2_Export fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value) {
    return get_status(comp, ST_STRING, s, value);
}
