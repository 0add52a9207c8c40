/* The FMI 3.0 face of the bilateral native edition: the FMI 3.0 co-simulation API over the
 * neutral core (native/core/bl_core.h), side by side with the FMI 2.0 face (native/fmi2/bl_fmi2.c),
 * as Reference-FMUs' fmi3Functions.c and fmi2Functions.c share their model code.  The rules of an
 * FMU of this project (value checks, calling sequence, statuses, fixed step, retuning, the FMU
 * state) are the core's, so an FMI 3.0 FMU gives the same numbers, the same refusals with the same
 * statuses and the same state handling as its FMI 2.0 twin; the core words its messages with the
 * FMI 3.0 names of the functions and states this face gives it.
 *
 * What FMI 3.0 changes is handled here:
 *   - instantiation: instantiationToken, a resource *path* (NULL is accepted: no model needs
 *     resources), no memory callbacks (the host's C library allocates), a logger without printf
 *     formatting;
 *   - types: Float64 <-> Real, Int32 <-> Integer and Enumeration (declared Int32), Boolean (bool)
 *     <-> Boolean; every value reference is checked against its FMI 3.0 type here; `time`, the
 *     independent variable FMI 3.0 requires, follows the declared variables;
 *   - enterInitializationMode carries FMI 2.0's setupExperiment times; exitInitializationMode
 *     enters Step Mode (no Event Mode: hasEventMode = false);
 *   - doStep reports terminateSimulation (a refused step ends the run) and lastSuccessfulTime.
 * Everything else an FMI 3.0 binary must export is refused with fmi3Error and a reason.
 */
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "bl_core.h"

extern const BLModel bl_model;

/* the FMI 3.0 name of each call of the core's calling-sequence table (NULL: FMI 3.0 has none) */
static const char *const CALLS[BL_N_CALLS] = {
    [BL_C_SET_DEBUG_LOGGING] = "setDebugLogging",
    [BL_C_FREE_INSTANCE] = "freeInstance",
    [BL_C_SETUP_EXPERIMENT] = "enterInitializationMode", /* it carries the experiment's times */
    [BL_C_ENTER_INIT] = "enterInitializationMode",
    [BL_C_EXIT_INIT] = "exitInitializationMode",
    [BL_C_TERMINATE] = "terminate",
    [BL_C_RESET] = "reset",
    [BL_C_GET] = "getFloat64", /* the getters and setters give their own names */
    [BL_C_SET] = "setFloat64",
    [BL_C_GET_STATE] = "getFMUState",
    [BL_C_SET_STATE] = "setFMUState",
    [BL_C_FREE_STATE] = "freeFMUState",
    [BL_C_STATE_SIZE] = "serializedFMUStateSize",
    [BL_C_SERIALIZE] = "serializeFMUState",
    [BL_C_DESERIALIZE] = "deserializeFMUState",
    [BL_C_DIRECTIONAL] = "getDirectionalDerivative",
    [BL_C_GET_OUTPUT_DER] = "getOutputDerivatives",
    [BL_C_DO_STEP] = "doStep",
};

/* the FMI 3.0 co-simulation states, by the core's modes (NULL: no such state in FMI 3.0) */
static const char *const MODES[BL_N_MODES] = {
    NULL, "instantiated", "initializationMode", "stepMode", NULL, "stepDiscarded", NULL, "terminated", "error"};

/* the host's logger, kept in the instance (NULL: nobody to tell) */
typedef struct {
    fmi3LogMessageCallback log_message;
    fmi3InstanceEnvironment env;
} Host;

static void log_fmi3(const void *host, const char *instance, int status, const char *category, const char *text) {
    const Host *h = (const Host *)host;
    (void)instance; /* the host knows its instance by its environment */
    if (h->log_message) h->log_message(h->env, (fmi3Status)status, category, text);
}

static const BLFace FACE = {CALLS, MODES, "fmi3InstantiateCoSimulation", "FMUState", log_fmi3};

#define INSTANCE() \
    BLInstance *c = bl_core_instance(instance); \
    if (!c) return fmi3Error

/* ------------------------------------------------------------------------------ instantiation */
FMI3_Export const char *fmi3GetVersion(void) { return fmi3Version; }

FMI3_Export fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                                           const fmi3String categories[]) {
    INSTANCE();
    return (fmi3Status)bl_core_set_debug_logging(c, loggingOn, nCategories, categories);
}

static void refuse_instance(const Host *host, const char *fmt, ...)
#if defined(__GNUC__) || defined(__clang__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
static void refuse_instance(const Host *host, const char *fmt, ...) {
    char text[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    log_fmi3(host, NULL, BL_ERROR, bl_core_category(BL_ERROR), text);
}

FMI3_Export fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath, fmi3Boolean visible,
    fmi3Boolean loggingOn, fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
    const fmi3ValueReference requiredIntermediateVariables[], size_t nRequiredIntermediateVariables,
    fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage,
    fmi3IntermediateUpdateCallback intermediateUpdate) {
    const BLModel *m = &bl_model;
    const char *call = FACE.instantiate;
    char path[4096];
    Host host;
    BLHost h;
    (void)visible, (void)earlyReturnAllowed, (void)requiredIntermediateVariables, (void)intermediateUpdate;
    host.log_message = logMessage;
    host.env = instanceEnvironment;
    if (!instantiationToken || strcmp(instantiationToken, m->guid) != 0) {
        refuse_instance(&host, "%s: instantiationToken %.100s does not match this FMU's %s", call,
                        instantiationToken ? instantiationToken : "(NULL)", m->guid);
        return NULL;
    }
    if (eventModeUsed) {
        refuse_instance(&host, "%s: eventModeUsed = true, but %s has no Event Mode (hasEventMode = false)", call,
                        m->model_name);
        return NULL;
    }
    if (nRequiredIntermediateVariables > 0) {
        refuse_instance(&host, "%s: %s provides no intermediate update (providesIntermediateUpdate = false): "
                        "requiredIntermediateVariables must be empty", call, m->model_name);
        return NULL;
    }
    if (resourcePath && *resourcePath && !(resourcePath[0] == '/' || resourcePath[0] == '\\' ||
                                           (resourcePath[1] == ':' && (resourcePath[2] == '/' || resourcePath[2] == '\\')))) {
        refuse_instance(&host, "%s: resourcePath '%.400s' is not an absolute path (FMI 3.0 passes the absolute path "
                        "of the FMU's resources folder)", call, resourcePath);
        return NULL;
    }
    /* NULL: the host has no resource folder to give, and no model of the project reads one */
    path[0] = '\0';
    if (resourcePath && strlen(resourcePath) < sizeof path) memcpy(path, resourcePath, strlen(resourcePath) + 1);
    if (resourcePath && (strlen(resourcePath) >= sizeof path || !bl_core_folder(path, "/\\"))) {
        refuse_instance(&host, "%s: resourcePath '%.400s' is not an existing folder", call, resourcePath);
        return NULL;
    }
    h.allocate = calloc;
    h.release = free;
    h.data = &host;
    h.size = sizeof host;
    return bl_core_instantiate(m, &FACE, &h, instanceName, path, loggingOn);
}

FMI3_Export fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                                      fmi3String resourcePath, fmi3Boolean visible,
                                                      fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                                      fmi3LogMessageCallback logMessage) {
    Host host = {logMessage, instanceEnvironment};
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    refuse_instance(&host, "fmi3InstantiateModelExchange: %s is a co-simulation FMU only", bl_model.model_name);
    return NULL;
}

FMI3_Export fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath, fmi3Boolean visible,
    fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage,
    fmi3ClockUpdateCallback clockUpdate, fmi3LockPreemptionCallback lockPreemption,
    fmi3UnlockPreemptionCallback unlockPreemption) {
    Host host = {logMessage, instanceEnvironment};
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    refuse_instance(&host, "fmi3InstantiateScheduledExecution: %s is a co-simulation FMU only", bl_model.model_name);
    return NULL;
}

FMI3_Export void fmi3FreeInstance(fmi3Instance instance) {
    BLInstance *c = bl_core_instance(instance);
    if (c) bl_core_free(c);
}

/* ------------------------------------------------------------------------- the run's phases */
FMI3_Export fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                                   fmi3Float64 tolerance, fmi3Float64 startTime,
                                                   fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    int st;
    INSTANCE();
    (void)toleranceDefined, (void)tolerance;
    st = bl_core_setup_experiment(c, startTime, stopTimeDefined, stopTime);
    return (fmi3Status)(st != BL_OK ? st : bl_core_enter_init(c));
}

FMI3_Export fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    INSTANCE();
    return (fmi3Status)bl_core_exit_init(c);
}

FMI3_Export fmi3Status fmi3Terminate(fmi3Instance instance) {
    INSTANCE();
    return (fmi3Status)bl_core_terminate(c);
}

FMI3_Export fmi3Status fmi3Reset(fmi3Instance instance) {
    INSTANCE();
    return (fmi3Status)bl_core_reset(c);
}

FMI3_Export fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                                  fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                  fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                                  fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    int st;
    INSTANCE();
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime) {
        bl_log(c, BL_ERROR, "doStep: eventHandlingNeeded, terminateSimulation, earlyReturn and "
               "lastSuccessfulTime must not be NULL");
        return fmi3Error;
    }
    st = bl_core_do_step(c, currentCommunicationPoint, communicationStepSize);
    *eventHandlingNeeded = fmi3False;
    *earlyReturn = fmi3False;
    /* a refused step (Discard) ends the run: the instance is in stepDiscarded, where only terminate,
     * the getters, setFMUState, reset and freeInstance are allowed */
    *terminateSimulation = st == BL_DISCARD ? fmi3True : fmi3False;
    *lastSuccessfulTime = bl_core_time(c); /* a refused step is refused whole: the time stays */
    return (fmi3Status)st;
}

FMI3_Export fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    INSTANCE();
    bl_log(c, BL_ERROR, "enterStepMode: %s has no Event Mode; exitInitializationMode enters Step Mode",
           bl_model.model_name);
    return fmi3Error;
}

FMI3_Export fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    INSTANCE();
    bl_log(c, BL_ERROR, "enterEventMode: %s has no Event Mode (hasEventMode = false)", bl_model.model_name);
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
         * Integer (bilateral.build.modeldesc.xml_type: libcosim drops Enumeration variables) */
        case BL_INTEGER:
        case BL_ENUMERATION: return T_INT32;
        case BL_BOOLEAN: return T_BOOLEAN;
        default: return T_STRING;
    }
}

/* 0 if the arguments of `call` are usable and every value reference is of `type` (named `type_name`) */
static int check_args(BLInstance *c, const char *call, int type, const char *type_name, const fmi3ValueReference vr[],
                      size_t nvr, const void *values, size_t nValues) {
    if (nvr == 0) return 0;
    if (!vr || !values) {
        bl_log(c, BL_ERROR, "%s: %s is NULL", call, !vr ? "valueReferences" : "values");
        return 1;
    }
    if (nValues != nvr) {
        bl_log(c, BL_ERROR, "%s: nValues = %lu but nValueReferences = %lu (every variable of %s is a scalar)",
               call, (unsigned long)nValues, (unsigned long)nvr, bl_model.model_name);
        return 1;
    }
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == TIME_VR && type == T_FLOAT64) {
            if (call[0] == 'g') continue;
            bl_log(c, BL_ERROR, "%s: time (value reference %u) is the independent variable; it cannot be set",
                   call, (unsigned)vr[i]);
            return 1;
        }
        if (fmi3_type(vr[i]) != type) {
            bl_log(c, BL_ERROR, "%s: value reference %u is not a%s %s variable", call, (unsigned)vr[i],
                   type_name[0] == 'I' ? "n" : "", type_name);
            return 1;
        }
    }
    return 0;
}

/* the calling sequence (the outputs of initialization mode computed first), then the FMI 3.0 types */
#define GETTER(NAME, TYPE, TYPE_NAME) \
    INSTANCE(); \
    const double *v = bl_core_values(c); \
    if (!bl_core_ready_to_get(c, NAME) || check_args(c, NAME, TYPE, TYPE_NAME, vr, nvr, values, nValues)) \
        return fmi3Error; \
    (void)v
#define SETTER(NAME, TYPE, TYPE_NAME) \
    INSTANCE(); \
    int ok = 1; \
    if (!bl_core_allowed(c, BL_C_SET, NAME) || check_args(c, NAME, TYPE, TYPE_NAME, vr, nvr, values, nValues)) \
        return fmi3Error
#define GET_VALUES(NAME, TYPE, CONVERT) \
    GETTER(NAME, TYPE, T_NAMES[TYPE]); \
    for (size_t i = 0; i < nvr; i++) values[i] = CONVERT; \
    return fmi3OK
#define SET_VALUES(NAME, TYPE, CONVERT) \
    SETTER(NAME, TYPE, T_NAMES[TYPE]); \
    for (size_t i = 0; i < nvr; i++) ok &= bl_core_set(c, vr[i], CONVERT); \
    return ok ? fmi3OK : fmi3Error

FMI3_Export fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                      fmi3Float64 values[], size_t nValues) {
    GET_VALUES("getFloat64", T_FLOAT64, vr[i] == TIME_VR ? bl_core_time(c) : v[vr[i]]);
}

FMI3_Export fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                    fmi3Int32 values[], size_t nValues) {
    GET_VALUES("getInt32", T_INT32, (fmi3Int32)v[vr[i]]);
}

FMI3_Export fmi3Status fmi3GetInt64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                    fmi3Int64 values[], size_t nValues) {
    GET_VALUES("getInt64", T_INT64, (fmi3Int64)v[vr[i]]);
}

FMI3_Export fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                      fmi3Boolean values[], size_t nValues) {
    GET_VALUES("getBoolean", T_BOOLEAN, v[vr[i]] != 0.0 ? fmi3True : fmi3False);
}

FMI3_Export fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                      const fmi3Float64 values[], size_t nValues) {
    SET_VALUES("setFloat64", T_FLOAT64, values[i]);
}

FMI3_Export fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 values[], size_t nValues) {
    SET_VALUES("setInt32", T_INT32, (double)values[i]);
}

/* an enumeration's items are 1..n: a value beyond Int32 is refused as out of range, as the nearest Int32 */
FMI3_Export fmi3Status fmi3SetInt64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int64 values[], size_t nValues) {
    SET_VALUES("setInt64", T_INT64, values[i] > INT32_MAX ? (double)INT32_MAX
                                    : values[i] < INT32_MIN ? (double)INT32_MIN : (double)values[i]);
}

FMI3_Export fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                      const fmi3Boolean values[], size_t nValues) {
    SET_VALUES("setBoolean", T_BOOLEAN, values[i] ? 1.0 : 0.0);
}

/* the types none of the project's variables has: the calling sequence, then every reference refused */
#define NO_GETTER(NAME, CTYPE) \
    FMI3_Export fmi3Status fmi3Get##NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, \
                                         CTYPE values[], size_t nValues) { \
        GETTER("get" #NAME, T_NONE, #NAME); \
        return fmi3OK; \
    }
#define NO_SETTER(NAME, CTYPE) \
    FMI3_Export fmi3Status fmi3Set##NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, \
                                         const CTYPE values[], size_t nValues) { \
        SETTER("set" #NAME, T_NONE, #NAME); \
        return ok ? fmi3OK : fmi3Error; \
    }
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
    GETTER("getBinary", T_NONE, "Binary");
    (void)valueSizes;
    return fmi3OK;
}

FMI3_Export fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                     const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    SETTER("setBinary", T_NONE, "Binary");
    (void)valueSizes;
    return ok ? fmi3OK : fmi3Error;
}

/* -------------------------------------------------------------------------------- FMU state */
FMI3_Export fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    INSTANCE();
    return (fmi3Status)bl_core_get_state(c, FMUState);
}

FMI3_Export fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    INSTANCE();
    return (fmi3Status)bl_core_set_state(c, FMUState);
}

FMI3_Export fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    INSTANCE();
    return (fmi3Status)bl_core_free_state(c, FMUState);
}

FMI3_Export fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    INSTANCE();
    return (fmi3Status)bl_core_state_size(c, FMUState, size);
}

FMI3_Export fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                             size_t size) {
    INSTANCE();
    return (fmi3Status)bl_core_serialize(c, FMUState, serializedState, size);
}

FMI3_Export fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                               fmi3FMUState *FMUState) {
    INSTANCE();
    return (fmi3Status)bl_core_deserialize(c, serializedState, size, FMUState);
}

/* ----------------------------------------------------------- what this FMU does not provide */
FMI3_Export fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                                const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues) {
    INSTANCE();
    (void)vr, (void)nvr, (void)orders, (void)values, (void)nValues;
    return (fmi3Status)bl_core_refuse(c, BL_C_GET_OUTPUT_DER, "not provided (maxOutputDerivativeOrder = 0)");
}

FMI3_Export fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                                    fmi3Float64 sensitivity[], size_t nSensitivity) {
    INSTANCE();
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed, (void)sensitivity;
    (void)nSensitivity;
    return (fmi3Status)bl_core_refuse(c, BL_C_DIRECTIONAL, "not provided (providesDirectionalDerivatives = false)");
}

/* a refusal with a reason, for a function whose every argument goes unused */
#if defined(__GNUC__) || defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-parameter"
#endif
#define NOT_PROVIDED(NAME, REASON) \
    { \
        INSTANCE(); \
        bl_log(c, BL_ERROR, "%s: %s", NAME, REASON); \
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
