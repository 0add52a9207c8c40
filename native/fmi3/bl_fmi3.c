/* The FMI 3.0 co-simulation layer of the bilateral native edition.
 *
 * One engine, two APIs.  The rules of an FMU of this project (value checks, calling sequence,
 * statuses, fixed step, retuning, the FMU state) live once, in the FMI 2.0 layer
 * (native/fmi2/bl_fmi2.c).  This file compiles that layer into the same translation unit with
 * its fmi2 functions renamed bl2_fmi2* and made static (nothing of FMI 2.0 is exported), and
 * maps the FMI 3.0 API onto it, as Reference-FMUs' fmi3Functions.c maps FMI 3.0 onto their
 * shared model code.  So an FMI 3.0 FMU gives the same numbers, the same refusals with the same
 * statuses and the same state handling as its FMI 2.0 twin, by construction.
 *
 * What FMI 3.0 changes is handled here:
 *   - instantiation: instantiationToken (the engine's GUID), a resource *path* (converted to the
 *     file: URI the engine reads; NULL is accepted: no model needs resources), no memory
 *     callbacks (the host's C library allocates), a logger without printf formatting;
 *   - types: Float64 <-> Real, Int32 <-> Integer and Enumeration (declared Int32), Boolean (bool) <->
 *     Boolean (int); every value reference is checked against its FMI 3.0 type here;
 *   - enterInitializationMode carries setupExperiment's times; exitInitializationMode enters
 *     Step Mode (no Event Mode: hasEventMode = false);
 *   - doStep reports terminateSimulation (a refused step ends the run, as the engine's
 *     fmi2Terminated status says) and lastSuccessfulTime;
 *   - messages name the FMI 3.0 function and states (the engine's names are translated).
 * Everything else an FMI 3.0 binary must export is refused with fmi3Error and a reason.
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "fmi3Functions.h"

/* ------------------------------------------------- the engine, private to this translation unit */
#include "fmi2Functions.h"
#undef fmi2FullName
#define fmi2FullName(name) bl2_##name
#undef FMI2_Export
#if defined(__GNUC__) || defined(__clang__)
#define FMI2_Export static __attribute__((unused))
#else
#define FMI2_Export static
#endif
#include "fmi2/bl_fmi2.c"

/* ------------------------------------------------------------------------------ the instance */
#define F3_MAGIC 0x424c4633u /* "BLF3" */

typedef struct {
    uint32_t magic;
    fmi2Component c; /* the engine's instance */
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
    /* the call under way: the engine's name for it and the FMI 3.0 name its messages must carry */
    const char *engine_call, *call;
} F3;

static F3 *self(fmi3Instance instance) {
    F3 *f = (F3 *)instance;
    return (f && f->magic == F3_MAGIC) ? f : NULL;
}

/* the engine's mode names -> FMI 3.0 states (NULL: no such state in FMI 3.0 co-simulation) */
static const char *const STATE_NAMES[][2] = {
    {"instantiated", "instantiated"}, {"initializationMode", "initializationMode"},
    {"stepComplete", "stepMode"},     {"stepFailed", "stepDiscarded"},
    {"terminated", "terminated"},     {"error", "error"},
    {"startAndEnd", NULL},            {"stepInProgress", NULL},
    {"stepCanceled", NULL}};

/* "X is not allowed in mode M (allowed: A, B)" with FMI 3.0 state names */
static void translate_states(const char *in, char *out, size_t len) {
    size_t j = 0;
    while (*in && j + 1 < len) {
        size_t n = strcspn(in, " ,()");
        const char *word = NULL;
        int known = 0;
        if (n == 0) {
            out[j++] = *in++;
            continue;
        }
        for (size_t k = 0; k < sizeof STATE_NAMES / sizeof STATE_NAMES[0]; k++)
            if (n == strlen(STATE_NAMES[k][0]) && strncmp(in, STATE_NAMES[k][0], n) == 0) known = 1, word = STATE_NAMES[k][1];
        if (!known) {
            j += (size_t)text_to(out + j, len - j, "%.*s", (int)n, in);
        } else if (word) {
            j += (size_t)text_to(out + j, len - j, "%s", word);
        } else if (in[n] == ',' && in[n + 1] == ' ') { /* a state FMI 3.0 lacks: dropped with its separator */
            n += 2;
        } else if (j >= 2 && out[j - 2] == ',' && out[j - 1] == ' ') {
            j -= 2;
        }
        in += n;
    }
    out[j] = '\0';
}

/* The engine's logger: messages arrive with every '%' doubled (FMI 2.0 loggers format them);
 * FMI 3.0 passes plain text.  A message that starts with the engine's name of the call under way
 * gets the FMI 3.0 name. */
static void engine_log(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                       fmi2String message, ...) {
    F3 *f = (F3 *)env;
    char plain[2048], named[2300], out[2600];
    size_t j = 0;
    (void)name;
    if (!f || !f->log || !message) return;
    for (const char *p = message; *p && j + 1 < sizeof plain; p++) {
        if (p[0] == '%' && p[1] == '%') p++;
        plain[j++] = *p;
    }
    plain[j] = '\0';
    if (f->engine_call && f->call) {
        size_t n = strlen(f->engine_call);
        if (strncmp(plain, f->engine_call, n) == 0 && (plain[n] == ':' || plain[n] == ' ' || plain[n] == '\0'))
            text_to(named, sizeof named, "%s%s", f->call, plain + n);
        else
            text_to(named, sizeof named, "%s", plain);
    } else {
        text_to(named, sizeof named, "%s", plain);
    }
    if (strstr(named, " is not allowed in mode "))
        translate_states(named, out, sizeof out);
    else
        text_to(out, sizeof out, "%s", named);
    f->log(f->env, (fmi3Status)status, category, out);
}

/* the call under way, for the messages; every API function starts with it */
#define CALL(ENGINE, NAME) \
    F3 *f = self(instance); \
    if (!f) return fmi3Error; \
    f->engine_call = ENGINE; \
    f->call = NAME

#define ENGINE ((BLInstance *)f->c)

/* ------------------------------------------------------------------------------ instantiation */
FMI3_Export const char *fmi3GetVersion(void) { return fmi3Version; }

FMI3_Export fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                                           const fmi3String categories[]) {
    CALL("setDebugLogging", "setDebugLogging");
    return (fmi3Status)fmi2SetDebugLogging(f->c, loggingOn ? fmi2True : fmi2False, nCategories, categories);
}

/* the file: URI (RFC 8089) of an absolute path, every byte outside [A-Za-z0-9-._~/:] percent-encoded */
static int path_to_uri(const char *path, char *uri, size_t len) {
    static const char HEX[] = "0123456789ABCDEF";
    size_t j = (size_t)text_to(uri, len, "file://");
    if (!(path[0] == '/' || path[0] == '\\')) {
        if (j + 1 >= len) return 0;
        uri[j++] = '/'; /* C:\dir -> file:///C:/dir */
    }
    for (const unsigned char *p = (const unsigned char *)path; *p; p++) {
        int ch = *p == '\\' ? '/' : *p;
        if (j + 4 >= len) return 0;
        if ((ch >= 'A' && ch <= 'Z') || (ch >= 'a' && ch <= 'z') || (ch >= '0' && ch <= '9') || strchr("-._~/:", ch))
            uri[j++] = (char)ch;
        else {
            uri[j++] = '%';
            uri[j++] = HEX[ch >> 4];
            uri[j++] = HEX[ch & 15];
        }
    }
    uri[j] = '\0';
    return 1;
}

static int is_folder(const char *path) {
    char buf[4096];
    struct stat st;
    size_t n = strlen(path);
    if (n == 0 || n >= sizeof buf) return 0;
    memcpy(buf, path, n + 1);
    while (n > 1 && (buf[n - 1] == '/' || buf[n - 1] == '\\')) buf[--n] = '\0'; /* stat("dir/") fails on Windows */
    return stat(buf, &st) == 0 && S_ISDIR(st.st_mode);
}

static void refuse_instance(fmi3LogMessageCallback log, fmi3InstanceEnvironment env, const char *fmt, ...)
#if defined(__GNUC__) || defined(__clang__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;
static void refuse_instance(fmi3LogMessageCallback log, fmi3InstanceEnvironment env, const char *fmt, ...) {
    char text[1024];
    va_list ap;
    if (!log) return;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    log(env, fmi3Error, CATEGORIES[2], text);
}

FMI3_Export fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath, fmi3Boolean visible,
    fmi3Boolean loggingOn, fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
    const fmi3ValueReference requiredIntermediateVariables[], size_t nRequiredIntermediateVariables,
    fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage,
    fmi3IntermediateUpdateCallback intermediateUpdate) {
    const BLModel *m = &bl_model;
    const char *call = "fmi3InstantiateCoSimulation";
    char uri[3 * 4096 + 16];
    fmi2CallbackFunctions callbacks;
    F3 *f;
    (void)earlyReturnAllowed, (void)requiredIntermediateVariables, (void)intermediateUpdate;
    /* the refusals the engine words for FMI 2.0 are made here first, in FMI 3.0 terms */
    if (!instantiationToken || strcmp(instantiationToken, m->guid) != 0) {
        refuse_instance(logMessage, instanceEnvironment, "%s: instantiationToken %.100s does not match this FMU's %s",
                        call, instantiationToken ? instantiationToken : "(NULL)", m->guid);
        return NULL;
    }
    if (eventModeUsed) {
        refuse_instance(logMessage, instanceEnvironment, "%s: eventModeUsed = true, but %s has no Event Mode "
                        "(hasEventMode = false)", call, m->model_name);
        return NULL;
    }
    if (nRequiredIntermediateVariables > 0) {
        refuse_instance(logMessage, instanceEnvironment, "%s: %s provides no intermediate update "
                        "(providesIntermediateUpdate = false): requiredIntermediateVariables must be empty",
                        call, m->model_name);
        return NULL;
    }
    if (resourcePath && *resourcePath && !(resourcePath[0] == '/' || resourcePath[0] == '\\' ||
                                           (resourcePath[1] == ':' && (resourcePath[2] == '/' || resourcePath[2] == '\\')))) {
        refuse_instance(logMessage, instanceEnvironment, "%s: resourcePath '%.400s' is not an absolute path (FMI 3.0 "
                        "passes the absolute path of the FMU's resources folder)", call, resourcePath);
        return NULL;
    }
    if (resourcePath && !is_folder(resourcePath)) {
        refuse_instance(logMessage, instanceEnvironment, "%s: resourcePath '%.400s' is not an existing folder", call,
                        resourcePath);
        return NULL;
    }
    /* NULL: the host has no resource folder to give, and no model of the project reads one */
    if (!path_to_uri(resourcePath ? resourcePath : "/", uri, sizeof uri)) {
        refuse_instance(logMessage, instanceEnvironment, "%s: resourcePath is too long", call);
        return NULL;
    }
    f = (F3 *)calloc(1, sizeof *f);
    if (!f) {
        refuse_instance(logMessage, instanceEnvironment, "%s: out of memory", call);
        return NULL;
    }
    f->magic = F3_MAGIC;
    f->env = instanceEnvironment;
    f->log = logMessage;
    f->engine_call = "fmi2Instantiate";
    f->call = call;
    callbacks.logger = engine_log;
    callbacks.allocateMemory = calloc;
    callbacks.freeMemory = free;
    callbacks.stepFinished = NULL;
    callbacks.componentEnvironment = f;
    f->c = fmi2Instantiate(instanceName, fmi2CoSimulation, instantiationToken, uri, &callbacks,
                           visible ? fmi2True : fmi2False, loggingOn ? fmi2True : fmi2False);
    if (!f->c) {
        clear_magic(&f->magic);
        free(f);
        return NULL;
    }
    return f;
}

FMI3_Export fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                                      fmi3String resourcePath, fmi3Boolean visible,
                                                      fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                                      fmi3LogMessageCallback logMessage) {
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    refuse_instance(logMessage, instanceEnvironment, "fmi3InstantiateModelExchange: %s is a co-simulation FMU only",
                    bl_model.model_name);
    return NULL;
}

FMI3_Export fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath, fmi3Boolean visible,
    fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage,
    fmi3ClockUpdateCallback clockUpdate, fmi3LockPreemptionCallback lockPreemption,
    fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    refuse_instance(logMessage, instanceEnvironment,
                    "fmi3InstantiateScheduledExecution: %s is a co-simulation FMU only", bl_model.model_name);
    return NULL;
}

FMI3_Export void fmi3FreeInstance(fmi3Instance instance) {
    F3 *f = self(instance);
    if (!f) return;
    f->engine_call = f->call = "freeInstance";
    fmi2FreeInstance(f->c);
    clear_magic(&f->magic); /* a store the optimiser keeps (bl_fmi2.c): a second free is refused */
    free(f);
}

/* ------------------------------------------------------------------------- the run's phases */
FMI3_Export fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                                   fmi3Float64 tolerance, fmi3Float64 startTime,
                                                   fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    fmi2Status st;
    CALL("setupExperiment", "enterInitializationMode");
    st = fmi2SetupExperiment(f->c, toleranceDefined ? fmi2True : fmi2False, tolerance, startTime,
                             stopTimeDefined ? fmi2True : fmi2False, stopTime);
    if (st != fmi2OK) return (fmi3Status)st;
    f->engine_call = "enterInitializationMode";
    return (fmi3Status)fmi2EnterInitializationMode(f->c);
}

FMI3_Export fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    CALL("exitInitializationMode", "exitInitializationMode");
    return (fmi3Status)fmi2ExitInitializationMode(f->c);
}

FMI3_Export fmi3Status fmi3Terminate(fmi3Instance instance) {
    CALL("terminate", "terminate");
    return (fmi3Status)fmi2Terminate(f->c);
}

FMI3_Export fmi3Status fmi3Reset(fmi3Instance instance) {
    CALL("reset", "reset");
    return (fmi3Status)fmi2Reset(f->c);
}

FMI3_Export fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                                  fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                  fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                                  fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    fmi2Status st;
    CALL("doStep", "doStep");
    if (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime) {
        bl_log(ENGINE, BL_ERROR, "doStep: eventHandlingNeeded, terminateSimulation, earlyReturn and "
               "lastSuccessfulTime must not be NULL");
        return fmi3Error;
    }
    st = fmi2DoStep(f->c, currentCommunicationPoint, communicationStepSize,
                    noSetFMUStatePriorToCurrentPoint ? fmi2True : fmi2False);
    *eventHandlingNeeded = fmi3False;
    *earlyReturn = fmi3False;
    /* a refused step (Discard) ends the run: the engine is in stepFailed, where only terminate,
     * the getters, setFMUState, reset and freeInstance are allowed */
    *terminateSimulation = st == fmi2Discard ? fmi3True : fmi3False;
    *lastSuccessfulTime = ENGINE->time; /* a refused step is refused whole: the time stays */
    return (fmi3Status)st;
}

FMI3_Export fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    CALL("enterStepMode", "enterStepMode");
    bl_log(ENGINE, BL_ERROR, "enterStepMode: %s has no Event Mode; exitInitializationMode enters Step Mode",
           bl_model.model_name);
    return fmi3Error;
}

FMI3_Export fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    CALL("enterEventMode", "enterEventMode");
    bl_log(ENGINE, BL_ERROR, "enterEventMode: %s has no Event Mode (hasEventMode = false)", bl_model.model_name);
    return fmi3Error;
}

/* ------------------------------------------------------------------------------ value access */
/* the FMI 3.0 types of the project's variables (BL_STRING: none of the models declares one) */
enum { T_FLOAT64, T_INT32, T_INT64, T_BOOLEAN, T_STRING, T_NONE };
static const char *const T_NAMES[] = {"Float64", "Int32", "Int64 (Enumeration)", "Boolean", "String", "?"};

/* FMI 3.0 requires an independent variable: `time`, with the value reference after the declared ones */
#define TIME_VR bl_model.nvars

static int fmi3_type(unsigned vr) {
    if (vr >= bl_model.nvars) return -1;
    switch (bl_model.vars[vr].type) {
        case BL_REAL: return T_FLOAT64;
        /* an Enumeration is declared as an Int32 with min/max, as the FMI 2.0 twin declares it as an
         * Integer (bilateral.fmi.modeldesc.xml_type: libcosim drops Enumeration variables) */
        case BL_INTEGER:
        case BL_ENUMERATION: return T_INT32;
        case BL_BOOLEAN: return T_BOOLEAN;
        default: return T_STRING;
    }
}

/* 0 if the arguments are usable and every value reference is of `type` (named `type_name`) */
static int check_args(F3 *f, int type, const char *type_name, const fmi3ValueReference vr[], size_t nvr,
                      const void *values, size_t nValues) {
    if (nvr == 0) return 0;
    if (!vr || !values) {
        bl_log(ENGINE, BL_ERROR, "%s: %s is NULL", f->call, !vr ? "valueReferences" : "values");
        return 1;
    }
    if (nValues != nvr) {
        bl_log(ENGINE, BL_ERROR, "%s: nValues = %lu but nValueReferences = %lu (every variable of %s is a scalar)",
               f->call, (unsigned long)nValues, (unsigned long)nvr, bl_model.model_name);
        return 1;
    }
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == TIME_VR && type == T_FLOAT64) {
            if (f->call[0] == 'g') continue;
            bl_log(ENGINE, BL_ERROR, "%s: time (value reference %u) is the independent variable; it cannot be set",
                   f->call, (unsigned)vr[i]);
            return 1;
        }
        if (fmi3_type(vr[i]) != type) {
            bl_log(ENGINE, BL_ERROR, "%s: value reference %u is not a%s %s variable", f->call, (unsigned)vr[i],
                   type_name[0] == 'I' ? "n" : "", type_name);
            return 1;
        }
    }
    return 0;
}

/* the engine checks the calling sequence with an empty call first, then the FMI 3.0 types here */
#define TYPED_CALL(ENGINE_NAME, NAME, TYPE, TYPE_NAME, SEQUENCE_CALL) \
    CALL(ENGINE_NAME, NAME); \
    if (SEQUENCE_CALL != fmi2OK || check_args(f, TYPE, TYPE_NAME, vr, nvr, values, nValues)) return fmi3Error
#define GETTER(ENGINE_NAME, NAME, TYPE, SEQUENCE_CALL) TYPED_CALL(ENGINE_NAME, NAME, TYPE, T_NAMES[TYPE], SEQUENCE_CALL)

#define SETTER GETTER

/* values converted chunk by chunk between the FMI 3.0 and the engine's C types */
#define CHUNK 64
#define CONVERTED_CALL(ENGINE_FN, ENGINE_T, CONVERT) \
    { \
        ENGINE_T buf[CHUNK]; \
        fmi2Status st = fmi2OK; \
        for (size_t i0 = 0; i0 < nvr; i0 += CHUNK) { \
            size_t n = nvr - i0 < CHUNK ? nvr - i0 : CHUNK; \
            fmi2Status s; \
            CONVERT \
            if (s > st) st = s; \
        } \
        return (fmi3Status)st; \
    }

FMI3_Export fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                      fmi3Float64 values[], size_t nValues) {
    GETTER("getReal", "getFloat64", T_FLOAT64, fmi2GetReal(f->c, NULL, 0, NULL));
    for (size_t i = 0; i < nvr; i++)
        if (vr[i] == TIME_VR) { /* one by one: the engine's values and the time */
            for (size_t k = 0; k < nvr; k++)
                if (vr[k] == TIME_VR) values[k] = ENGINE->time;
                else if (fmi2GetReal(f->c, (const fmi2ValueReference *)vr + k, 1, values + k) != fmi2OK) return fmi3Error;
            return fmi3OK;
        }
    return (fmi3Status)fmi2GetReal(f->c, (const fmi2ValueReference *)vr, nvr, values);
}

FMI3_Export fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                    fmi3Int32 values[], size_t nValues) {
    GETTER("getInteger", "getInt32", T_INT32, fmi2GetInteger(f->c, NULL, 0, NULL));
    return (fmi3Status)fmi2GetInteger(f->c, (const fmi2ValueReference *)vr, nvr, (fmi2Integer *)values);
}

FMI3_Export fmi3Status fmi3GetInt64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                    fmi3Int64 values[], size_t nValues) {
    GETTER("getInteger", "getInt64", T_INT64, fmi2GetInteger(f->c, NULL, 0, NULL));
    CONVERTED_CALL(fmi2GetInteger, fmi2Integer,
                   s = fmi2GetInteger(f->c, (const fmi2ValueReference *)vr + i0, n, buf);
                   for (size_t i = 0; i < n && s == fmi2OK; i++) values[i0 + i] = buf[i];)
}

FMI3_Export fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                      fmi3Boolean values[], size_t nValues) {
    GETTER("getBoolean", "getBoolean", T_BOOLEAN, fmi2GetBoolean(f->c, NULL, 0, NULL));
    CONVERTED_CALL(fmi2GetBoolean, fmi2Boolean,
                   s = fmi2GetBoolean(f->c, (const fmi2ValueReference *)vr + i0, n, buf);
                   for (size_t i = 0; i < n && s == fmi2OK; i++) values[i0 + i] = buf[i] ? fmi3True : fmi3False;)
}

FMI3_Export fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                      const fmi3Float64 values[], size_t nValues) {
    SETTER("setReal", "setFloat64", T_FLOAT64, fmi2SetReal(f->c, NULL, 0, NULL));
    return (fmi3Status)fmi2SetReal(f->c, (const fmi2ValueReference *)vr, nvr, values);
}

FMI3_Export fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 values[], size_t nValues) {
    SETTER("setInteger", "setInt32", T_INT32, fmi2SetInteger(f->c, NULL, 0, NULL));
    return (fmi3Status)fmi2SetInteger(f->c, (const fmi2ValueReference *)vr, nvr, (const fmi2Integer *)values);
}

FMI3_Export fmi3Status fmi3SetInt64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int64 values[], size_t nValues) {
    SETTER("setInteger", "setInt64", T_INT64, fmi2SetInteger(f->c, NULL, 0, NULL));
    /* an enumeration's items are 1..n: a value beyond int is refused as out of range by the engine */
    CONVERTED_CALL(fmi2SetInteger, fmi2Integer,
                   for (size_t i = 0; i < n; i++) buf[i] = values[i0 + i] > INT32_MAX ? INT32_MAX
                                                           : values[i0 + i] < INT32_MIN ? INT32_MIN
                                                           : (fmi2Integer)values[i0 + i];
                   s = fmi2SetInteger(f->c, (const fmi2ValueReference *)vr + i0, n, buf);)
}

FMI3_Export fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                      const fmi3Boolean values[], size_t nValues) {
    SETTER("setBoolean", "setBoolean", T_BOOLEAN, fmi2SetBoolean(f->c, NULL, 0, NULL));
    CONVERTED_CALL(fmi2SetBoolean, fmi2Boolean,
                   for (size_t i = 0; i < n; i++) buf[i] = values[i0 + i] ? fmi2True : fmi2False;
                   s = fmi2SetBoolean(f->c, (const fmi2ValueReference *)vr + i0, n, buf);)
}

/* the types none of the project's variables has: the calling sequence, then every reference refused */
#define NO_VARIABLES_OF(KIND, NAME, CALL_NAME, CTYPE, ENGINE_NAME, SEQUENCE_CALL) \
    FMI3_Export fmi3Status fmi3##KIND##NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, \
                                            CTYPE values[], size_t nValues) { \
        TYPED_CALL(ENGINE_NAME, CALL_NAME, T_NONE, #NAME, SEQUENCE_CALL); \
        return fmi3OK; \
    }
#define NO_GETTER(NAME, CTYPE) NO_VARIABLES_OF(Get, NAME, "get" #NAME, CTYPE, "getReal", fmi2GetReal(f->c, NULL, 0, NULL))
#define NO_SETTER(NAME, CTYPE) \
    NO_VARIABLES_OF(Set, NAME, "set" #NAME, const CTYPE, "setReal", fmi2SetReal(f->c, NULL, 0, NULL))
NO_GETTER(Float32, fmi3Float32)
NO_GETTER(Int8, fmi3Int8)
NO_GETTER(UInt8, fmi3UInt8)
NO_GETTER(Int16, fmi3Int16)
NO_GETTER(UInt16, fmi3UInt16)
NO_GETTER(UInt32, fmi3UInt32)
NO_GETTER(UInt64, fmi3UInt64)
NO_GETTER(String, fmi3String)
NO_SETTER(Float32, fmi3Float32)
NO_SETTER(Int8, fmi3Int8)
NO_SETTER(UInt8, fmi3UInt8)
NO_SETTER(Int16, fmi3Int16)
NO_SETTER(UInt16, fmi3UInt16)
NO_SETTER(UInt32, fmi3UInt32)
NO_SETTER(UInt64, fmi3UInt64)
NO_SETTER(String, fmi3String)

FMI3_Export fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                     size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    TYPED_CALL("getReal", "getBinary", T_NONE, "Binary", fmi2GetReal(f->c, NULL, 0, NULL));
    (void)valueSizes;
    return fmi3OK;
}

FMI3_Export fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                     const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    TYPED_CALL("setReal", "setBinary", T_NONE, "Binary", fmi2SetReal(f->c, NULL, 0, NULL));
    (void)valueSizes;
    return fmi3OK;
}

/* -------------------------------------------------------------------------------- FMU state */
FMI3_Export fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    CALL("getFMUstate", "getFMUState");
    return (fmi3Status)fmi2GetFMUstate(f->c, FMUState);
}

FMI3_Export fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    CALL("setFMUstate", "setFMUState");
    return (fmi3Status)fmi2SetFMUstate(f->c, FMUState);
}

FMI3_Export fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    CALL("freeFMUstate", "freeFMUState");
    return (fmi3Status)fmi2FreeFMUstate(f->c, FMUState);
}

FMI3_Export fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    CALL("serializedFMUstateSize", "serializedFMUStateSize");
    return (fmi3Status)fmi2SerializedFMUstateSize(f->c, FMUState, size);
}

FMI3_Export fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                             size_t size) {
    CALL("serializeFMUstate", "serializeFMUState");
    return (fmi3Status)fmi2SerializeFMUstate(f->c, FMUState, (fmi2Byte *)serializedState, size);
}

FMI3_Export fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                               fmi3FMUState *FMUState) {
    CALL("deSerializeFMUstate", "deserializeFMUState");
    return (fmi3Status)fmi2DeSerializeFMUstate(f->c, (const fmi2Byte *)serializedState, size, FMUState);
}

/* ----------------------------------------------------------- what this FMU does not provide */
FMI3_Export fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                                const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues) {
    CALL("getRealOutputDerivatives", "getOutputDerivatives");
    (void)nValues;
    return (fmi3Status)fmi2GetRealOutputDerivatives(f->c, (const fmi2ValueReference *)vr, nvr,
                                                    (const fmi2Integer *)orders, values);
}

FMI3_Export fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                                    fmi3Float64 sensitivity[], size_t nSensitivity) {
    CALL("getDirectionalDerivative", "getDirectionalDerivative");
    (void)nSeed, (void)nSensitivity;
    return (fmi3Status)fmi2GetDirectionalDerivative(f->c, (const fmi2ValueReference *)unknowns, nUnknowns,
                                                    (const fmi2ValueReference *)knowns, nKnowns, seed, sensitivity);
}

/* a refusal with a reason, for a function whose every argument goes unused */
#if defined(__GNUC__) || defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-parameter"
#endif
#define NOT_PROVIDED(NAME, REASON) \
    { \
        CALL(NAME, NAME); \
        bl_log(ENGINE, BL_ERROR, "%s: %s", NAME, REASON); \
        return fmi3Error; \
    }
#define CLOCKS "this FMU has no clocks"
#define ME_ONLY "a Model Exchange function; this FMU is a co-simulation FMU only"

FMI3_Export fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                                size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                                const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                                size_t nSensitivity)
    NOT_PROVIDED("getAdjointDerivative", "not provided (providesAdjointDerivatives = false)")
FMI3_Export fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                                           size_t *nDependencies)
    NOT_PROVIDED("getNumberOfVariableDependencies", "not provided (the dependencies are in the modelDescription)")
FMI3_Export fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                                   size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                                   size_t elementIndicesOfIndependents[],
                                                   fmi3DependencyKind dependencyKinds[], size_t nDependencies)
    NOT_PROVIDED("getVariableDependencies", "not provided (the dependencies are in the modelDescription)")
FMI3_Export fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance)
    NOT_PROVIDED("enterConfigurationMode", "this FMU has no structural parameters")
FMI3_Export fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance)
    NOT_PROVIDED("exitConfigurationMode", "this FMU has no structural parameters")
FMI3_Export fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                    fmi3Clock values[]) NOT_PROVIDED("getClock", CLOCKS)
FMI3_Export fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Clock values[]) NOT_PROVIDED("setClock", CLOCKS)
FMI3_Export fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                              fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
    NOT_PROVIDED("getIntervalDecimal", CLOCKS)
FMI3_Export fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                               fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                               fmi3IntervalQualifier qualifiers[])
    NOT_PROVIDED("getIntervalFraction", CLOCKS)
FMI3_Export fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                           fmi3Float64 shifts[]) NOT_PROVIDED("getShiftDecimal", CLOCKS)
FMI3_Export fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                            fmi3UInt64 counters[], fmi3UInt64 resolutions[])
    NOT_PROVIDED("getShiftFraction", CLOCKS)
FMI3_Export fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                              const fmi3Float64 intervals[]) NOT_PROVIDED("setIntervalDecimal", CLOCKS)
FMI3_Export fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                               const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
    NOT_PROVIDED("setIntervalFraction", CLOCKS)
FMI3_Export fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                           const fmi3Float64 shifts[]) NOT_PROVIDED("setShiftDecimal", CLOCKS)
FMI3_Export fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                            const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
    NOT_PROVIDED("setShiftFraction", CLOCKS)
FMI3_Export fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance)
    NOT_PROVIDED("evaluateDiscreteStates", "not provided (providesEvaluateDiscreteStates = false)")
FMI3_Export fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                                fmi3Boolean *terminateSimulation,
                                                fmi3Boolean *nominalsOfContinuousStatesChanged,
                                                fmi3Boolean *valuesOfContinuousStatesChanged,
                                                fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime)
    NOT_PROVIDED("updateDiscreteStates", "this FMU has no Event Mode (hasEventMode = false)")
FMI3_Export fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                                  fmi3Float64 activationTime)
    NOT_PROVIDED("activateModelPartition", "a Scheduled Execution function; this FMU is a co-simulation FMU only")
FMI3_Export fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) NOT_PROVIDED("enterContinuousTimeMode", ME_ONLY)
FMI3_Export fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                                   fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
    NOT_PROVIDED("completedIntegratorStep", ME_ONLY)
FMI3_Export fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) NOT_PROVIDED("setTime", ME_ONLY)
FMI3_Export fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                               size_t nContinuousStates) NOT_PROVIDED("setContinuousStates", ME_ONLY)
FMI3_Export fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                                         size_t nContinuousStates)
    NOT_PROVIDED("getContinuousStateDerivatives", ME_ONLY)
FMI3_Export fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[],
                                              size_t nEventIndicators) NOT_PROVIDED("getEventIndicators", ME_ONLY)
FMI3_Export fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[],
                                               size_t nContinuousStates) NOT_PROVIDED("getContinuousStates", ME_ONLY)
FMI3_Export fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                                         size_t nContinuousStates)
    NOT_PROVIDED("getNominalsOfContinuousStates", ME_ONLY)
FMI3_Export fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
    NOT_PROVIDED("getNumberOfEventIndicators", ME_ONLY)
FMI3_Export fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
    NOT_PROVIDED("getNumberOfContinuousStates", ME_ONLY)
#if defined(__GNUC__) || defined(__clang__)
#pragma GCC diagnostic pop
#endif
