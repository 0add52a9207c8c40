/* The generic FMI 2.0 co-simulation layer of the bilateral native edition.
 *
 * One file for every model: it knows the FMI calling sequence, the variable table of the model it
 * is linked with (the face's `bl_model`, generated variable table inside) and nothing of the
 * application.  The rules are the pythonfmu edition's (src/bilateral/fmi/face.py), with the FMI
 * statuses a C FMU can give:
 *
 *   fmi2Error    invalid argument (NULL, unknown value reference, wrong type, NaN/inf, out of
 *                range, a fixed parameter after initialization) or a call out of sequence; the
 *                refused value is not stored and the instance keeps its mode, so nothing is lost;
 *                a refused set of parameters at exitInitializationMode moves it to `error`
 *   fmi2Discard  a refused step: a step size other than the fixed one, a refused tunable change,
 *                a divergence; the instance moves to `stepFailed` (setFMUstate, reset, terminate)
 *
 * Errors and warnings always reach the host's logger; debug messages (status OK) only when
 * logging is on, as the Reference-FMUs do.  Every instance is one block from the host's
 * allocator plus the algorithm's state block; there are no globals.
 */
#include <ctype.h>
#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "fmi2Functions.h"
#include "bl_model.h"
#include "bl_repr.h"
#include "bl_fnv1a.h"

#if defined(_WIN32) && !defined(S_ISDIR)
#define S_ISDIR(m) (((m) & _S_IFMT) == _S_IFDIR)
#endif

extern const BLModel bl_model;

/* ------------------------------------------------------------------ modes and calling sequence */
enum {
    M_START_END = 1u << 0,
    M_INSTANTIATED = 1u << 1,
    M_INIT = 1u << 2,
    M_STEP_COMPLETE = 1u << 3,
    M_STEP_IN_PROGRESS = 1u << 4,
    M_STEP_FAILED = 1u << 5,
    M_STEP_CANCELED = 1u << 6,
    M_TERMINATED = 1u << 7,
    M_ERROR = 1u << 8
};
#define N_MODES 9
static const char *const MODE_NAMES[N_MODES] = {
    "startAndEnd", "instantiated", "initializationMode", "stepComplete", "stepInProgress",
    "stepFailed", "stepCanceled", "terminated", "error"};

#define M_ANY_INSTANCE (M_INSTANTIATED | M_INIT | M_STEP_COMPLETE | M_STEP_IN_PROGRESS | M_STEP_FAILED \
                        | M_STEP_CANCELED | M_TERMINATED | M_ERROR)
#define M_AFTER_INIT (M_INIT | M_STEP_COMPLETE | M_STEP_FAILED | M_STEP_CANCELED | M_TERMINATED | M_ERROR)

/* FMI 2.0 co-simulation state machine (spec section 4.2.4): where each call is allowed */
enum {
    C_SET_DEBUG_LOGGING, C_FREE_INSTANCE, C_SETUP_EXPERIMENT, C_ENTER_INIT, C_EXIT_INIT, C_TERMINATE,
    C_RESET, C_GET, C_SET, C_GET_STATE, C_SET_STATE, C_FREE_STATE, C_SERIALIZE, C_DIRECTIONAL,
    C_SET_INPUT_DER, C_GET_OUTPUT_DER, C_DO_STEP, C_CANCEL_STEP, C_GET_STATUS, N_CALLS
};
static const struct {
    const char *name;
    unsigned allowed;
} CALLS[N_CALLS] = {
    {"setDebugLogging", M_ANY_INSTANCE},
    {"freeInstance", M_ANY_INSTANCE & ~M_STEP_IN_PROGRESS},
    {"setupExperiment", M_INSTANTIATED},
    {"enterInitializationMode", M_INSTANTIATED},
    {"exitInitializationMode", M_INIT},
    {"terminate", M_STEP_COMPLETE | M_STEP_FAILED},
    {"reset", M_ANY_INSTANCE & ~M_STEP_IN_PROGRESS},
    {"getReal", M_AFTER_INIT}, /* and the other getters, named by the caller */
    {"setReal", M_INSTANTIATED | M_INIT | M_STEP_COMPLETE},
    {"getFMUstate", M_ANY_INSTANCE & ~M_STEP_IN_PROGRESS},
    {"setFMUstate", M_ANY_INSTANCE & ~M_STEP_IN_PROGRESS},
    {"freeFMUstate", M_ANY_INSTANCE & ~M_STEP_IN_PROGRESS},
    {"serialization", M_ANY_INSTANCE & ~M_STEP_IN_PROGRESS},
    {"getDirectionalDerivative", M_AFTER_INIT},
    {"setRealInputDerivatives", M_INSTANTIATED | M_INIT | M_STEP_COMPLETE},
    {"getRealOutputDerivatives", M_STEP_COMPLETE | M_STEP_FAILED | M_STEP_CANCELED | M_TERMINATED | M_ERROR},
    {"doStep", M_STEP_COMPLETE},
    {"cancelStep", M_STEP_IN_PROGRESS},
    {"getStatus", M_STEP_COMPLETE | M_STEP_IN_PROGRESS | M_STEP_FAILED | M_TERMINATED},
};

/* the log categories of the modelDescription (the same as the pythonfmu edition's) */
#define N_CATEGORIES 5
static const char *const CATEGORIES[N_CATEGORIES] = {
    "logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal", "logAll"};
#define CAT_ALL 4

#define TIME_TOLERANCE 1e-9 /* relative, as the pythonfmu edition */
#define INSTANCE_MAGIC 0x424c4931u /* "BLI1" */
#define STATE_MAGIC 0x424c5332u    /* "BLS2": with the checksum */
#define WHY_LEN 768

struct BLInstance {
    uint32_t magic;
    const BLModel *model;
    fmi2CallbackLogger logger;
    fmi2CallbackAllocateMemory allocate;
    fmi2CallbackFreeMemory release;
    fmi2ComponentEnvironment env;
    char *name;
    char *resources; /* the resource folder as a file-system path */
    int logging_on;
    unsigned categories; /* bit i: CATEGORIES[i] enabled for debug messages */
    unsigned mode;
    double time, start_time, stop_time, latched_step;
    int stop_defined, first_step_done, built, dirty, retune_pending;
    double *v;              /* the values, by value reference */
    unsigned char *changed; /* tunable parameters set after initialization, not yet applied */
    unsigned char *warned;  /* bl_first_warning */
    void *state;
    size_t state_size;
    BLInstance *parent;   /* a sub-instance (bl_sub_instance): the instance whose logger it uses */
    BLInstance **subs;    /* the sub-instances made so far, by index */
    unsigned nsubs;
    char why[WHY_LEN];
};

/* the FMU state: this header, the values, the pending changes, the algorithm's state block.
 * checksum: 64-bit FNV-1a over every byte of the block, these 8 bytes taken as zero (see
 * state_checksum); reserved keeps the header a multiple of 16 bytes. */
typedef struct {
    uint32_t magic, guid_hash;
    uint64_t total, nvars, state_size;
    uint32_t mode;
    int32_t stop_defined, first_step_done, built, dirty, retune_pending, pad;
    double time, start_time, stop_time, latched_step;
    uint64_t checksum, reserved;
} SavedState;

/* Clear a magic number so that a later call with the freed pointer is refused (best effort).  A
 * plain `x->magic = 0; free(x);` is a dead store the optimiser removes (the object's lifetime
 * ends at free); a store through a volatile lvalue is a side effect it must perform (C99
 * 5.1.2.3).  Reading the magic of a freed block is still undefined behaviour and the allocator
 * may reuse the memory: the guard catches the common mistake (free twice, call after free before
 * the memory is reused), it cannot be reliable without a registry of live instances, and a
 * registry would be a global. */
static void clear_magic(uint32_t *magic) { *(volatile uint32_t *)magic = 0; }

/* --------------------------------------------------------------------------------- logging */
/* snprintf whose truncation is intended (messages are cut, never overflow) */
#if defined(__GNUC__) || defined(__clang__)
__attribute__((format(printf, 3, 4)))
#endif
static int text_to(char *buf, size_t len, const char *fmt, ...) {
    va_list ap;
    int n;
    va_start(ap, fmt);
    n = vsnprintf(buf, len, fmt, ap);
    va_end(ap);
    return n < 0 ? 0 : (size_t)n < len ? n : (int)(len ? len - 1 : 0);
}

static void send(fmi2CallbackLogger logger, fmi2ComponentEnvironment env, const char *name, int status,
                 const char *category, const char *text) {
    /* the host treats the message as a printf format: double every '%' */
    char out[2048];
    size_t j = 0;
    for (const char *p = text; *p && j + 2 < sizeof out; p++) {
        if (*p == '%') out[j++] = '%';
        out[j++] = *p;
    }
    out[j] = '\0';
    logger(env, name, (fmi2Status)status, category, out);
}

static const char *status_category(int status) {
    switch (status) {
        case BL_WARNING: return CATEGORIES[0];
        case BL_DISCARD: return CATEGORIES[1];
        case BL_ERROR: return CATEGORIES[2];
        case BL_FATAL: return CATEGORIES[3];
        default: return CATEGORIES[CAT_ALL];
    }
}

static void vlog(BLInstance *c, int status, const char *fmt, va_list ap) {
    char text[2048];
    size_t j = 0;
    if (c && c->parent) { /* a sub-instance: "<its name>: " under the instance's name */
        j = (size_t)text_to(text, sizeof text, "%s: ", c->name);
        c = c->parent;
    }
    if (!c || !c->logger) return;
    if (status == BL_OK && !(c->logging_on && (c->categories & (1u << CAT_ALL)))) return;
    vsnprintf(text + j, sizeof text - j, fmt, ap);
    send(c->logger, c->env, c->name, status, status_category(status), text);
}

void bl_log(BLInstance *c, int status, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vlog(c, status, fmt, ap);
    va_end(ap);
}

int bl_first_warning(BLInstance *c, unsigned vr) {
    if (!c || vr >= c->model->nvars || c->warned[vr]) return 0;
    c->warned[vr] = 1;
    return 1;
}

/* ------------------------------------------------------------------------ number formatting */
char *bl_value_text(const BLVar *var, double x, char *buf, size_t len) {
    if (var->type == BL_REAL) return bl_repr(buf, len, x);
    if (var->type == BL_BOOLEAN) text_to(buf, len, "%s", x != 0.0 ? "True" : "False");
    else text_to(buf, len, "%.0f", x);
    return buf;
}

/* ------------------------------------------------------------------------------- helpers */
static const char *type_name(int type) {
    switch (type) {
        case BL_REAL: return "Real";
        case BL_BOOLEAN: return "Boolean";
        case BL_STRING: return "String";
        default: return "Integer"; /* Integer and Enumeration share fmi2GetInteger/fmi2SetInteger */
    }
}

static int mode_index(unsigned mode) {
    for (int i = 0; i < N_MODES; i++)
        if (mode == (1u << i)) return i;
    return 0;
}

/* 1 if `call` (named `name`, or by the table) is allowed now; otherwise the error is logged */
static int allowed_as(BLInstance *c, int call, const char *name) {
    char list[256];
    size_t j = 0;
    if (CALLS[call].allowed & c->mode) return 1;
    list[0] = '\0';
    for (int i = 0; i < N_MODES; i++)
        if (CALLS[call].allowed & (1u << i))
            j += (size_t)text_to(list + j, sizeof list - j, "%s%s", j ? ", " : "", MODE_NAMES[i]);
    bl_log(c, BL_ERROR, "%s is not allowed in mode %s (allowed: %s)", name ? name : CALLS[call].name,
           MODE_NAMES[mode_index(c->mode)], list);
    return 0;
}

static int allowed(BLInstance *c, int call) { return allowed_as(c, call, NULL); }

static BLInstance *instance(fmi2Component comp) {
    BLInstance *c = (BLInstance *)comp;
    return (c && c->magic == INSTANCE_MAGIC && !c->parent) ? c : NULL;
}

static int close_to(double a, double b) {
    double scale = fabs(a) > fabs(b) ? fabs(a) : fabs(b);
    if (scale < 1.0) scale = 1.0;
    return fabs(a - b) <= TIME_TOLERANCE * scale;
}

static uint32_t fnv1a(const char *s) {
    uint32_t h = 2166136261u;
    for (; *s; s++) h = (h ^ (unsigned char)*s) * 16777619u;
    return h;
}

static void *allocate(BLInstance *c, size_t size) { return c->allocate(1, size ? size : 1); }

static char *copy_string(fmi2CallbackAllocateMemory alloc, const char *s) {
    size_t n = strlen(s) + 1;
    char *d = (char *)alloc(1, n);
    if (d) memcpy(d, s, n);
    return d;
}

static void reset_values(BLInstance *c) {
    const BLModel *m = c->model;
    for (unsigned i = 0; i < m->nvars; i++) c->v[i] = m->vars[i].start;
    memset(c->changed, 0, m->nvars);
    memset(c->warned, 0, m->nvars);
    c->time = c->start_time = c->stop_time = 0.0;
    c->latched_step = 0.0;
    c->stop_defined = c->first_step_done = c->built = c->retune_pending = 0;
    c->dirty = 1;
}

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
    struct stat st;
    if (!uri || !*uri) {
        text_to(why, why_len, "fmuResourceLocation is %s; a file: URI of the FMU's resources folder is required",
                 uri ? "empty" : "NULL");
        return 0;
    }
    if (strlen(uri) < 5 || (strncmp(uri, "file:", 5) != 0 && strncmp(uri, "FILE:", 5) != 0)) {
        text_to(why, why_len, "fmuResourceLocation '%.400s' is not a file: URI", uri);
        return 0;
    }
    p = uri + 5;
    if (p[0] == '/' && p[1] == '/') { /* an authority: empty or localhost */
        const char *host = p + 2, *end = strchr(host, '/');
        size_t n = end ? (size_t)(end - host) : strlen(host);
        if (!end || (n != 0 && !(n == 9 && strncmp(host, "localhost", 9) == 0))) {
            text_to(why, why_len, "fmuResourceLocation '%.400s': only a local file: URI (no host, or localhost) "
                                   "with an absolute path can be used", uri);
            return 0;
        }
        p = end;
    }
    if (*p != '/') {
        text_to(why, why_len, "fmuResourceLocation '%.400s' has no absolute path", uri);
        return 0;
    }
    for (; *p && *p != '?' && *p != '#'; p++) {
        int ch = (unsigned char)*p;
        if (ch == '%') {
            int hi = hexval(p[1]), lo = hi < 0 ? -1 : hexval(p[2]);
            if (lo < 0 || (hi == 0 && lo == 0)) {
                text_to(why, why_len, "fmuResourceLocation '%.400s' has a bad percent-encoding", uri);
                return 0;
            }
            ch = hi * 16 + lo;
            p += 2;
        }
        if (j + 1 >= len) {
            text_to(why, why_len, "fmuResourceLocation is too long");
            return 0;
        }
        path[j++] = (char)ch;
    }
    path[j] = '\0';
#ifdef _WIN32
    if (j >= 3 && path[0] == '/' && isalpha((unsigned char)path[1]) && path[2] == ':') memmove(path, path + 1, j);
#endif
    while (j > 1 && path[j - 1] == '/') path[--j] = '\0'; /* stat() of "dir/" fails on Windows */
    if (stat(path, &st) != 0 || !S_ISDIR(st.st_mode)) {
        text_to(why, why_len, "fmuResourceLocation '%.400s': the folder %.400s does not exist", uri, path);
        return 0;
    }
    return 1;
}

/* ---------------------------------------------------------------------------- common calls */
FMI2_Export const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
FMI2_Export const char *fmi2GetVersion(void) { return fmi2Version; }

FMI2_Export fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t n,
                                           const fmi2String categories[]) {
    BLInstance *c = instance(comp);
    unsigned mask = 0;
    if (!c) return fmi2Error;
    if (!allowed(c, C_SET_DEBUG_LOGGING)) return fmi2Error;
    if (n > 0 && !categories) {
        bl_log(c, BL_ERROR, "setDebugLogging: categories is NULL but nCategories = %lu", (unsigned long)n);
        return fmi2Error;
    }
    for (size_t i = 0; i < n; i++) {
        int k = -1;
        for (int j = 0; j < N_CATEGORIES; j++)
            if (categories[i] && strcmp(categories[i], CATEGORIES[j]) == 0) k = j;
        if (k < 0) {
            bl_log(c, BL_ERROR, "setDebugLogging: unknown log category '%.200s'",
                   categories[i] ? categories[i] : "(NULL)");
            return fmi2Error;
        }
        mask |= 1u << k;
    }
    c->logging_on = loggingOn ? 1 : 0;
    c->categories = n == 0 ? (1u << N_CATEGORIES) - 1 : mask;
    return fmi2OK;
}

FMI2_Export fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                          fmi2String fmuResourceLocation,
                                          const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                                          fmi2Boolean loggingOn) {
    const BLModel *m = &bl_model;
    char why[WHY_LEN], msg[WHY_LEN + 64], path[4096];
    const char *name = (instanceName && *instanceName) ? instanceName : "?";
    BLInstance *c;
    unsigned char *block;
    size_t head, nv = m->nvars;
    (void)visible;
    if (!functions || !functions->logger) return NULL; /* nobody to tell why */
#define REFUSE(...) do { \
        text_to(msg, sizeof msg, __VA_ARGS__); \
        send(functions->logger, functions->componentEnvironment, name, BL_ERROR, CATEGORIES[2], msg); \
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
    /* one block: the instance, the values, the changed and warned flags */
    head = (sizeof(BLInstance) + 7u) & ~(size_t)7u;
    block = (unsigned char *)functions->allocateMemory(1, head + nv * sizeof(double) + 2 * nv + 1);
    if (!block) {
        send(functions->logger, functions->componentEnvironment, name, BL_ERROR, CATEGORIES[2],
             "fmi2Instantiate: out of memory");
        return NULL;
    }
    c = (BLInstance *)block;
    memset(c, 0, sizeof *c);
    c->model = m;
    c->logger = functions->logger;
    c->allocate = functions->allocateMemory;
    c->release = functions->freeMemory;
    c->env = functions->componentEnvironment;
    c->v = (double *)(block + head);
    c->changed = block + head + nv * sizeof(double);
    c->warned = c->changed + nv;
    c->name = copy_string(c->allocate, instanceName);
    c->resources = copy_string(c->allocate, path);
    if (!c->name || !c->resources) {
        send(functions->logger, functions->componentEnvironment, name, BL_ERROR, CATEGORIES[2],
             "fmi2Instantiate: out of memory");
        if (c->name) c->release(c->name);
        if (c->resources) c->release(c->resources);
        c->release(block);
        return NULL;
    }
    c->magic = INSTANCE_MAGIC;
    c->logging_on = loggingOn ? 1 : 0;
    c->categories = (1u << N_CATEGORIES) - 1;
    c->mode = M_INSTANTIATED;
    reset_values(c);
    bl_log(c, BL_OK, "fmi2Instantiate: %s, resources in %s", m->model_name, c->resources);
    return c;
}

static void free_state_block(BLInstance *c) {
    if (c->state) c->release(c->state);
    c->state = NULL;
    c->state_size = 0;
}

BLInstance *bl_sub_instance(BLInstance *c, unsigned index, const BLModel *model, const char *name) {
    BLInstance *sub;
    size_t head = (sizeof(BLInstance) + 7u) & ~(size_t)7u;
    if (!c || c->parent) return NULL;
    if (index < c->nsubs && c->subs[index]) return c->subs[index];
    if (index >= c->nsubs) { /* a longer table, the made ones kept */
        BLInstance **subs = (BLInstance **)allocate(c, (index + 1) * sizeof *subs);
        if (!subs) return NULL;
        for (unsigned i = 0; i < index + 1; i++) subs[i] = i < c->nsubs ? c->subs[i] : NULL;
        if (c->subs) c->release(c->subs);
        c->subs = subs;
        c->nsubs = index + 1;
    }
    /* one block: the sub-instance and its warned flags; it has no values or state of its own */
    sub = (BLInstance *)allocate(c, head + model->nvars + 1);
    if (!sub) return NULL;
    memset(sub, 0, sizeof *sub);
    sub->magic = INSTANCE_MAGIC;
    sub->model = model;
    sub->parent = c;
    sub->name = copy_string(c->allocate, name);
    if (!sub->name) {
        c->release(sub);
        return NULL;
    }
    sub->warned = (unsigned char *)sub + head;
    memset(sub->warned, 0, model->nvars);
    c->subs[index] = sub;
    return sub;
}

static void free_sub_instances(BLInstance *c) {
    for (unsigned i = 0; i < c->nsubs; i++)
        if (c->subs[i]) {
            c->release(c->subs[i]->name);
            clear_magic(&c->subs[i]->magic);
            c->release(c->subs[i]);
        }
    if (c->subs) c->release(c->subs);
    c->subs = NULL;
    c->nsubs = 0;
}

FMI2_Export void fmi2FreeInstance(fmi2Component comp) {
    BLInstance *c = instance(comp);
    if (!c || !allowed(c, C_FREE_INSTANCE)) return;
    free_state_block(c);
    free_sub_instances(c);
    c->release(c->name);
    c->release(c->resources);
    clear_magic(&c->magic);
    c->release(c);
}

FMI2_Export fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                                           fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    BLInstance *c = instance(comp);
    (void)toleranceDefined;
    (void)tolerance;
    if (!c) return fmi2Error;
    if (!allowed(c, C_SETUP_EXPERIMENT)) return fmi2Error;
    if (!isfinite(startTime) || (stopTimeDefined && !(isfinite(stopTime) && stopTime >= startTime))) {
        char a[32], b[32];
        bl_log(c, BL_ERROR, "setupExperiment: start time %s / stop time %s: times must be finite and "
               "stop >= start", bl_repr(a, sizeof a, startTime), bl_repr(b, sizeof b, stopTime));
        return fmi2Error;
    }
    c->time = c->start_time = startTime;
    c->stop_defined = stopTimeDefined ? 1 : 0;
    c->stop_time = stopTime;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
    BLInstance *c = instance(comp);
    if (!c) return fmi2Error;
    if (!allowed(c, C_ENTER_INIT)) return fmi2Error;
    c->mode = M_INIT;
    return fmi2OK;
}

/* setup(): a fresh state block for the current parameters, the sample at the start time */
static int build(BLInstance *c) {
    const BLModel *m = c->model;
    size_t size;
    c->why[0] = '\0';
    if (m->check && m->check(c->v, c->why, sizeof c->why) != 0) {
        char reason[WHY_LEN];
        memcpy(reason, c->why, sizeof reason);
        text_to(c->why, sizeof c->why, "parameter check: %s", reason);
        c->built = 0;
        return 0;
    }
    size = m->state_size(c->v, 0.0);
    if (size != c->state_size || !c->state) {
        free_state_block(c);
        c->state = allocate(c, size);
        if (!c->state) {
            text_to(c->why, sizeof c->why, "out of memory (%lu bytes of state)", (unsigned long)size);
            return 0;
        }
        c->state_size = size;
    }
    memset(c->state, 0, size ? size : 1);
    if (m->setup(c, c->state, c->v, c->time, c->why, sizeof c->why) != 0) {
        c->built = 0;
        return 0;
    }
    c->built = 1;
    c->dirty = 0;
    return 1;
}

FMI2_Export fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    BLInstance *c = instance(comp);
    if (!c) return fmi2Error;
    if (!allowed(c, C_EXIT_INIT)) return fmi2Error;
    if (!build(c)) {
        bl_log(c, BL_ERROR, "exitInitializationMode: %s%s",
               strncmp(c->why, "parameter check: ", 17) ? "model setup refused the parameters: " : "", c->why);
        c->mode = M_ERROR;
        return fmi2Error;
    }
    c->mode = M_STEP_COMPLETE;
    bl_log(c, BL_OK, "exitInitializationMode: %s built (%lu bytes of state)", c->model->model_name,
           (unsigned long)c->state_size);
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2Terminate(fmi2Component comp) {
    BLInstance *c = instance(comp);
    if (!c) return fmi2Error;
    if (!allowed(c, C_TERMINATE)) return fmi2Error;
    c->mode = M_TERMINATED;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2Reset(fmi2Component comp) {
    BLInstance *c = instance(comp);
    if (!c) return fmi2Error;
    if (!allowed(c, C_RESET)) return fmi2Error;
    free_state_block(c);
    reset_values(c);
    c->mode = M_INSTANTIATED;
    return fmi2OK;
}

/* ---------------------------------------------------------------------------- value access */
/* 0 if every value reference can be read as `type`; else the error is logged */
static int check_refs(BLInstance *c, const char *call, const fmi2ValueReference vr[], size_t nvr,
                      const void *values, int type) {
    const BLModel *m = c->model;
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
                   type == BL_INTEGER ? "n" : "", type_name(type));
            return 1;
        }
    }
    return 0;
}

/* outputs read in initialization mode are computed from the values set so far */
static int ready_to_get(BLInstance *c, const char *call) {
    if (!allowed_as(c, C_GET, call)) return 0;
    if (c->mode == M_INIT && c->dirty && !build(c)) {
        bl_log(c, BL_ERROR, "%s: the outputs cannot be computed: %s", call, c->why);
        return 0;
    }
    return 1;
}

FMI2_Export fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    BLInstance *c = instance(comp);
    if (!c) return fmi2Error;
    if (!ready_to_get(c, "getReal") || check_refs(c, "getReal", vr, nvr, value, BL_REAL)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) value[i] = c->v[vr[i]];
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                      fmi2Integer value[]) {
    BLInstance *c = instance(comp);
    if (!c) return fmi2Error;
    if (!ready_to_get(c, "getInteger") || check_refs(c, "getInteger", vr, nvr, value, BL_INTEGER)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) value[i] = (fmi2Integer)c->v[vr[i]];
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                      fmi2Boolean value[]) {
    BLInstance *c = instance(comp);
    if (!c) return fmi2Error;
    if (!ready_to_get(c, "getBoolean") || check_refs(c, "getBoolean", vr, nvr, value, BL_BOOLEAN)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) value[i] = c->v[vr[i]] != 0.0 ? fmi2True : fmi2False;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                     fmi2String value[]) {
    BLInstance *c = instance(comp);
    if (!c) return fmi2Error;
    /* the project's models declare no String variables: every reference is refused */
    if (!ready_to_get(c, "getString") || check_refs(c, "getString", vr, nvr, value, BL_STRING)) return fmi2Error;
    return fmi2OK;
}

/* why `x` is not a valid value of var (the pythonfmu edition's Var.check_value), or NULL */
static const char *check_value(const BLVar *var, double x, char *buf, size_t len) {
    char t[40];
    if (var->type == BL_REAL) {
        if (isnan(x)) return "NaN is not a valid value";
        if (isinf(x)) { text_to(buf, len, "%s is not finite", bl_repr(t, sizeof t, x)); return buf; }
    }
    if (var->flags & BL_HAS_MIN) {
        if ((var->flags & BL_MIN_EXCLUSIVE) && !(x > var->min)) { text_to(buf, len, "must be > %s", var->min_text); return buf; }
        if (!(var->flags & BL_MIN_EXCLUSIVE) && !(x >= var->min)) { text_to(buf, len, "must be >= %s", var->min_text); return buf; }
    }
    if (var->flags & BL_HAS_MAX) {
        if ((var->flags & BL_MAX_EXCLUSIVE) && !(x < var->max)) { text_to(buf, len, "must be < %s", var->max_text); return buf; }
        if (!(var->flags & BL_MAX_EXCLUSIVE) && !(x <= var->max)) { text_to(buf, len, "must be <= %s", var->max_text); return buf; }
    }
    return NULL;
}

const char *bl_check_value(const BLVar *var, double x, char *buf, size_t len) { return check_value(var, x, buf, len); }

/* store one value after the pythonfmu edition's checks; 0 if refused (logged, value kept) */
static int set_one(BLInstance *c, fmi2ValueReference vr, double x) {
    const BLVar *var = &c->model->vars[vr];
    char reason[256], shown[40], kept[40];
    const char *why = NULL;
    if (var->causality == BL_OUTPUT) why = "it is an output and cannot be set";
    else if (c->mode == M_STEP_COMPLETE && var->causality == BL_PARAMETER && var->variability != BL_TUNABLE) {
        text_to(reason, sizeof reason, "%s is a fixed parameter; it cannot be changed after initialization "
                 "(it stays %s)", var->name, bl_value_text(var, c->v[vr], kept, sizeof kept));
        why = reason;
    } else why = check_value(var, x, reason, sizeof reason);
    if (why) {
        bl_log(c, BL_ERROR, "%s = %s refused: %s", var->name, bl_value_text(var, x, shown, sizeof shown), why);
        return 0;
    }
    c->v[vr] = x;
    if (c->mode == M_STEP_COMPLETE) {
        if (var->causality == BL_PARAMETER) c->changed[vr] = 1, c->retune_pending = 1;
    } else {
        c->dirty = 1;
    }
    return 1;
}

#define SET_VALUES(TYPE, CALL, CONVERT) \
    BLInstance *c = instance(comp); \
    int ok = 1; \
    if (!c) return fmi2Error; \
    if (!allowed_as(c, C_SET, CALL) || check_refs(c, CALL, vr, nvr, value, TYPE)) return fmi2Error; \
    for (size_t i = 0; i < nvr; i++) ok &= set_one(c, vr[i], CONVERT); \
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
    BLInstance *c = instance(comp);
    if (!c) return fmi2Error;
    if (!allowed_as(c, C_SET, "setString") || check_refs(c, "setString", vr, nvr, value, BL_STRING)) return fmi2Error;
    return fmi2OK;
}

/* ------------------------------------------------------------------------------- FMU state */
static size_t saved_size(const BLInstance *c) {
    size_t nv = c->model->nvars;
    return sizeof(SavedState) + nv * sizeof(double) + ((nv + 7u) & ~(size_t)7u) + c->state_size;
}

/* 64-bit FNV-1a over the block's `total` bytes, the checksum field taken as 8 zero bytes.  Why
 * FNV-1a: no table, byte-wise (the same on every platform and endianness), and each step
 * x -> (x ^ byte) * prime is a bijection of the 64-bit state, so any damage confined to one byte
 * (every single flipped bit, every changed byte) always changes the result; other damage goes
 * unnoticed with probability about 2^-64.  It is no defence against a block made on purpose:
 * that is what the range checks below (and each model's validate hook) are for. */
static uint64_t state_checksum(const unsigned char *b, size_t total) {
    const size_t at = offsetof(SavedState, checksum);
    uint64_t h = BL_FNV1A_OFFSET;
    for (size_t i = 0; i < total; i++) h = bl_fnv1a(h, i - at < 8u ? 0u : b[i]);
    return h;
}

static void save_into(const BLInstance *c, SavedState *s) {
    size_t nv = c->model->nvars;
    unsigned char *p = (unsigned char *)(s + 1);
    memset(s, 0, sizeof *s); /* the header's padding too: the checksum covers every byte */
    s->magic = STATE_MAGIC;
    s->guid_hash = fnv1a(c->model->guid);
    s->total = saved_size(c);
    s->nvars = nv;
    s->state_size = c->state_size;
    s->mode = c->mode;
    s->stop_defined = c->stop_defined;
    s->first_step_done = c->first_step_done;
    s->built = c->built;
    s->dirty = c->dirty;
    s->retune_pending = c->retune_pending;
    s->pad = 0;
    s->time = c->time;
    s->start_time = c->start_time;
    s->stop_time = c->stop_time;
    s->latched_step = c->latched_step;
    s->checksum = 0;
    s->reserved = 0;
    memcpy(p, c->v, nv * sizeof(double));
    p += nv * sizeof(double);
    memset(p, 0, (nv + 7u) & ~(size_t)7u);
    memcpy(p, c->changed, nv);
    p += (nv + 7u) & ~(size_t)7u;
    if (c->state_size) memcpy(p, c->state, c->state_size);
    s->checksum = state_checksum((const unsigned char *)s, (size_t)s->total);
}

/* 1 if s (of `size` bytes) is a state of this model */
static int valid_state(BLInstance *c, const SavedState *s, size_t size, const char *call) {
    size_t nv = c->model->nvars;
    if (!s || size < sizeof(SavedState) || s->magic != STATE_MAGIC || s->guid_hash != fnv1a(c->model->guid)
        || s->nvars != nv || s->total != size || s->state_size > size
        || s->total != sizeof(SavedState) + nv * sizeof(double) + ((nv + 7u) & ~(size_t)7u) + s->state_size
        || (s->mode & M_ANY_INSTANCE) == 0) {
        bl_log(c, BL_ERROR, "%s: not a state of this FMU (%s)", call, c->model->model_name);
        return 0;
    }
    return 1;
}

#define STEP_MODES (M_STEP_COMPLETE | M_STEP_FAILED | M_STEP_CANCELED | M_TERMINATED)

/* Why the whole block s (aligned, its header checked by valid_state) cannot be taken, or NULL:
 * the checksum, then every field the layer keeps, the values, the pending changes and, where the
 * block will be stepped (stepComplete), the model's own checks of its state block. */
static const char *state_damage(BLInstance *c, const SavedState *s, char *why, size_t why_len) {
    const BLModel *m = c->model;
    size_t nv = m->nvars;
    const double *v = (const double *)(const void *)(s + 1);
    const unsigned char *changed = (const unsigned char *)(v + nv);
    const unsigned char *block = changed + ((nv + 7u) & ~(size_t)7u);
    char reason[256];
    int flags[5];
    if (state_checksum((const unsigned char *)s, (size_t)s->total) != s->checksum)
        return "its checksum does not match its bytes (a damaged or altered state)";
    if (mode_index(s->mode) == 0 && s->mode != M_START_END) return "its mode is not one mode";
    flags[0] = s->stop_defined, flags[1] = s->first_step_done, flags[2] = s->built, flags[3] = s->dirty;
    flags[4] = s->retune_pending;
    for (int i = 0; i < 5; i++)
        if (flags[i] != 0 && flags[i] != 1) return "a flag of its header is neither 0 nor 1";
    {   /* padding and reserved fields zero, as save_into writes them: the header rebuilt from its fields */
        SavedState h;
        memset(&h, 0, sizeof h);
        h.magic = s->magic, h.guid_hash = s->guid_hash, h.total = s->total, h.nvars = s->nvars;
        h.state_size = s->state_size, h.mode = s->mode, h.stop_defined = s->stop_defined;
        h.first_step_done = s->first_step_done, h.built = s->built, h.dirty = s->dirty;
        h.retune_pending = s->retune_pending, h.time = s->time, h.start_time = s->start_time;
        h.stop_time = s->stop_time, h.latched_step = s->latched_step, h.checksum = s->checksum;
        if (memcmp(&h, s, sizeof h) != 0) return "a reserved field of its header is not zero";
    }
    if (!isfinite(s->time) || !isfinite(s->start_time) || (s->stop_defined && !isfinite(s->stop_time)))
        return "its times are not finite";
    if (!isfinite(s->latched_step) || s->latched_step < 0.0 || (s->first_step_done != 0) != (s->latched_step > 0.0))
        return "its latched communication step is not consistent with its first-step flag";
    if ((s->mode & STEP_MODES) && (!s->built || s->dirty)) return "it is in a step mode but not built";
    if (s->first_step_done && !(s->mode & STEP_MODES)) return "it has stepped but is not in a step mode";
    for (size_t i = 0; i < nv; i++) {
        const BLVar *var = &m->vars[i];
        const double x = v[i];
        if (var->type == BL_INTEGER || var->type == BL_ENUMERATION || var->type == BL_BOOLEAN) {
            if (!(x >= -2147483648.0 && x <= 2147483647.0 && x == floor(x))
                || (var->type == BL_BOOLEAN && x != 0.0 && x != 1.0)) {
                text_to(why, why_len, "its value of %s is not a valid %s", var->name, type_name(var->type));
                return why;
            }
        }
        if (var->causality != BL_OUTPUT) {
            const char *bad = check_value(var, x, reason, sizeof reason);
            if (bad) {
                text_to(why, why_len, "its value of %s is refused: %s", var->name, bad);
                return why;
            }
        }
        if (changed[i] > 1 || (changed[i] && (!s->retune_pending || var->causality != BL_PARAMETER ||
                                              var->variability != BL_TUNABLE)))
            return "its pending parameter changes are not consistent";
    }
    for (size_t i = nv; i < ((nv + 7u) & ~(size_t)7u); i++)
        if (changed[i]) return "a reserved byte after its pending changes is not zero";
    if (s->mode == M_STEP_COMPLETE) { /* the block the next doStep runs */
        if (!m->validate) {
            if (s->state_size) return "it holds a state block, but this model keeps none";
        } else if (m->validate(v, block, (size_t)s->state_size, s->first_step_done ? s->latched_step : 0.0, reason,
                               sizeof reason) != 0) {
            text_to(why, why_len, "its %s state is refused: %s", m->model_name, reason);
            return why;
        }
    }
    return NULL;
}

/* 1 if the block s (aligned) can be taken; otherwise the reason is logged */
static int whole_state(BLInstance *c, const SavedState *s, const char *call) {
    char why[WHY_LEN];
    const char *damage;
    if (!valid_state(c, s, s->magic == STATE_MAGIC ? (size_t)s->total : 0, call)) return 0;
    damage = state_damage(c, s, why, sizeof why);
    if (damage) {
        bl_log(c, BL_ERROR, "%s: state refused (the instance keeps its own): %s", call, damage);
        return 0;
    }
    return 1;
}

FMI2_Export fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate) {
    BLInstance *c = instance(comp);
    SavedState *s;
    size_t size;
    if (!c) return fmi2Error;
    if (!allowed(c, C_GET_STATE)) return fmi2Error;
    if (!FMUstate) {
        bl_log(c, BL_ERROR, "getFMUstate: FMUstate is NULL");
        return fmi2Error;
    }
    size = saved_size(c);
    s = (SavedState *)*FMUstate;
    if (s && (s->magic != STATE_MAGIC || s->total != size)) { /* not reusable: a new block */
        if (s->magic != STATE_MAGIC) {
            bl_log(c, BL_ERROR, "getFMUstate: *FMUstate is not a state of this FMU");
            return fmi2Error;
        }
        clear_magic(&s->magic);
        c->release(s);
        s = NULL;
    }
    if (!s) s = (SavedState *)allocate(c, size);
    if (!s) {
        *FMUstate = NULL;
        bl_log(c, BL_ERROR, "getFMUstate: out of memory");
        return fmi2Error;
    }
    save_into(c, s);
    *FMUstate = s;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate FMUstate) {
    BLInstance *c = instance(comp);
    const SavedState *s = (const SavedState *)FMUstate;
    const unsigned char *p;
    size_t nv;
    if (!c) return fmi2Error;
    if (!allowed(c, C_SET_STATE)) return fmi2Error;
    if (!s) {
        bl_log(c, BL_ERROR, "setFMUstate: FMUstate is NULL");
        return fmi2Error;
    }
    /* the whole block checked before anything of the instance changes: refused, it keeps its state */
    if (!whole_state(c, s, "setFMUstate")) return fmi2Error;
    nv = c->model->nvars;
    if (s->state_size != c->state_size || !c->state) {
        void *block = allocate(c, (size_t)s->state_size);
        if (!block) {
            bl_log(c, BL_ERROR, "setFMUstate: out of memory");
            return fmi2Error;
        }
        free_state_block(c);
        c->state = block;
        c->state_size = (size_t)s->state_size;
    }
    p = (const unsigned char *)(s + 1);
    memcpy(c->v, p, nv * sizeof(double));
    p += nv * sizeof(double);
    memcpy(c->changed, p, nv);
    p += (nv + 7u) & ~(size_t)7u;
    if (c->state_size) memcpy(c->state, p, c->state_size);
    c->mode = s->mode;
    c->stop_defined = s->stop_defined;
    c->first_step_done = s->first_step_done;
    c->built = s->built;
    c->dirty = s->dirty;
    c->retune_pending = s->retune_pending;
    c->time = s->time;
    c->start_time = s->start_time;
    c->stop_time = s->stop_time;
    c->latched_step = s->latched_step;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate) {
    BLInstance *c = instance(comp);
    SavedState *s;
    if (!c) return fmi2Error;
    if (!allowed(c, C_FREE_STATE)) return fmi2Error;
    if (!FMUstate || !*FMUstate) return fmi2OK;
    s = (SavedState *)*FMUstate;
    if (s->magic != STATE_MAGIC) {
        bl_log(c, BL_ERROR, "freeFMUstate: not a state of this FMU");
        return fmi2Error;
    }
    clear_magic(&s->magic);
    c->release(s);
    *FMUstate = NULL;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate FMUstate, size_t *size) {
    BLInstance *c = instance(comp);
    const SavedState *s = (const SavedState *)FMUstate;
    if (!c) return fmi2Error;
    if (!allowed(c, C_SERIALIZE)) return fmi2Error;
    if (!size || !s || !valid_state(c, s, s->magic == STATE_MAGIC ? (size_t)s->total : 0, "serializedFMUstateSize"))
        return fmi2Error;
    *size = (size_t)s->total;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate FMUstate, fmi2Byte bytes[],
                                             size_t size) {
    BLInstance *c = instance(comp);
    const SavedState *s = (const SavedState *)FMUstate;
    if (!c) return fmi2Error;
    if (!allowed(c, C_SERIALIZE)) return fmi2Error;
    if (!s || !valid_state(c, s, s->magic == STATE_MAGIC ? (size_t)s->total : 0, "serializeFMUstate"))
        return fmi2Error;
    if (!bytes) {
        bl_log(c, BL_ERROR, "serializeFMUstate: serializedState is NULL (a buffer of %lu bytes is needed)",
               (unsigned long)s->total);
        return fmi2Error;
    }
    if (size < s->total) {
        bl_log(c, BL_ERROR, "serializeFMUstate: the buffer of %lu bytes is too small (%lu needed)",
               (unsigned long)size, (unsigned long)s->total);
        return fmi2Error;
    }
    memcpy(bytes, s, (size_t)s->total);
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte bytes[], size_t size,
                                               fmi2FMUstate *FMUstate) {
    BLInstance *c = instance(comp);
    SavedState head, *s;
    if (!c) return fmi2Error;
    if (!allowed(c, C_SERIALIZE)) return fmi2Error;
    if (!FMUstate || !bytes || size < sizeof head) {
        bl_log(c, BL_ERROR, "deSerializeFMUstate: %s", !FMUstate ? "FMUstate is NULL" : "not a state of this FMU");
        return fmi2Error;
    }
    memcpy(&head, bytes, sizeof head); /* the bytes may be unaligned */
    if (!valid_state(c, &head, size, "deSerializeFMUstate")) return fmi2Error;
    s = (SavedState *)allocate(c, size);
    if (!s) {
        bl_log(c, BL_ERROR, "deSerializeFMUstate: out of memory");
        return fmi2Error;
    }
    memcpy(s, bytes, size);
    if (!whole_state(c, s, "deSerializeFMUstate")) { /* refused: *FMUstate as it was */
        clear_magic(&s->magic);
        c->release(s);
        return fmi2Error;
    }
    if (*FMUstate && ((SavedState *)*FMUstate)->magic == STATE_MAGIC) fmi2FreeFMUstate(c, FMUstate);
    *FMUstate = s;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference vUnknown_ref[],
                                                    size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                                    size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    BLInstance *c = instance(comp);
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    if (!c) return fmi2Error;
    if (allowed(c, C_DIRECTIONAL))
        bl_log(c, BL_ERROR, "getDirectionalDerivative: not provided (providesDirectionalDerivative = false)");
    return fmi2Error;
}

/* ------------------------------------------------------------------------- co-simulation */
FMI2_Export fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                                   const fmi2Integer order[], const fmi2Real value[]) {
    BLInstance *c = instance(comp);
    (void)vr, (void)nvr, (void)order, (void)value;
    if (!c) return fmi2Error;
    if (allowed(c, C_SET_INPUT_DER))
        bl_log(c, BL_ERROR, "setRealInputDerivatives: this FMU does not interpolate inputs (canInterpolateInputs = false)");
    return fmi2Error;
}

FMI2_Export fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                                    const fmi2Integer order[], fmi2Real value[]) {
    BLInstance *c = instance(comp);
    (void)vr, (void)nvr, (void)order, (void)value;
    if (!c) return fmi2Error;
    if (allowed(c, C_GET_OUTPUT_DER))
        bl_log(c, BL_ERROR, "getRealOutputDerivatives: not provided (maxOutputDerivativeOrder = 0)");
    return fmi2Error;
}

static fmi2Status refuse_step(BLInstance *c, const char *reason) {
    char t[40];
    bl_log(c, BL_DISCARD, "doStep at t = %s refused: %s", bl_repr(t, sizeof t, c->time), reason);
    c->mode = M_STEP_FAILED;
    return fmi2Discard;
}

/* the communication step every step must equal: 1 a fixed period, 2 the latched first step, 0 none */
static int reference_step(BLInstance *c, double *h) {
    const BLModel *m = c->model;
    if (m->fixed_step) {
        if (m->fixed_step(c->v, h)) return 1;
    } else if (m->step_vr >= 0) {
        *h = c->v[m->step_vr];
        return 1;
    }
    if (m->constant_step && c->first_step_done) {
        *h = c->latched_step;
        return 2;
    }
    return 0;
}

FMI2_Export fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real t, fmi2Real h, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    BLInstance *c = instance(comp);
    const BLModel *m;
    char a[40], b[40], d[40], reason[WHY_LEN + 64];
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!c) return fmi2Error;
    if (!allowed(c, C_DO_STEP)) return fmi2Error;
    m = c->model;
    if (!(isfinite(h) && h > 0.0)) {
        bl_log(c, BL_ERROR, "doStep at t = %s refused: communication step size %s must be > 0",
               bl_repr(a, sizeof a, c->time), bl_repr(b, sizeof b, h));
        return fmi2Error;
    }
    if (!isfinite(t) || !close_to(t, c->time)) {
        bl_log(c, BL_ERROR, "doStep at t = %s refused: communication point %s does not match the FMU time %s",
               bl_repr(a, sizeof a, c->time), bl_repr(b, sizeof b, t), bl_repr(d, sizeof d, c->time));
        return fmi2Error;
    }
    if (!c->first_step_done) {
        if (m->check_step) {
            int rc = m->check_step(c, c->v, h, c->why, sizeof c->why);
            if (rc == BL_ERROR) { /* an argument it can never take: refused, the instance unchanged */
                bl_log(c, BL_ERROR, "doStep at t = %s refused: %s", bl_repr(a, sizeof a, c->time), c->why);
                return fmi2Error;
            }
            if (rc != 0) return refuse_step(c, c->why);
        }
        if (m->begin) {
            size_t size = m->state_size(c->v, h);
            if (size != c->state_size) { /* a block of the new size, the first bytes kept */
                void *block = allocate(c, size);
                if (!block) return refuse_step(c, "out of memory");
                memcpy(block, c->state, size < c->state_size ? size : c->state_size);
                free_state_block(c);
                c->state = block;
                c->state_size = size;
            }
            if (m->begin(c, c->state, c->v, h, c->why, sizeof c->why) != 0) return refuse_step(c, c->why);
        }
        c->latched_step = h;
        c->first_step_done = 1;
    }
    {
        double ref;
        int fixed = reference_step(c, &ref);
        if (fixed && fabs(h - ref) > TIME_TOLERANCE * ref) {
            if (fixed == 1)
                text_to(reason, sizeof reason, "communication step %s s differs from the fixed sample period %s = %s s",
                         bl_repr(a, sizeof a, h), m->step_vr >= 0 ? m->vars[m->step_vr].name : "of this model",
                         bl_repr(b, sizeof b, ref));
            else
                text_to(reason, sizeof reason, "communication step %s s differs from the first step %s s; this "
                         "model needs a constant step", bl_repr(a, sizeof a, h), bl_repr(b, sizeof b, ref));
            return refuse_step(c, reason);
        }
    }
    if (c->retune_pending) {
        c->retune_pending = 0;
        if (!m->retune) {
            text_to(c->why, sizeof c->why, "parameters cannot be changed while running");
        }
        if (!m->retune || m->retune(c, c->state, c->v, c->changed, c->why, sizeof c->why) != 0) {
            memset(c->changed, 0, m->nvars);
            text_to(reason, sizeof reason, "tunable parameter change refused: %s", c->why);
            return refuse_step(c, reason);
        }
        memset(c->changed, 0, m->nvars);
    }
    if (m->step(c, c->state, c->v, t, h, c->why, sizeof c->why) != 0) return refuse_step(c, c->why);
    c->time = t + h;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2CancelStep(fmi2Component comp) {
    BLInstance *c = instance(comp);
    if (!c) return fmi2Error;
    allowed(c, C_CANCEL_STEP); /* doStep never returns fmi2Pending: never allowed */
    return fmi2Error;
}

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
    BLInstance *c = instance(comp);
    const char *call = STATUS_GETTERS[type].call;
    int failed;
    if (!c) return fmi2Error;
    if (!allowed(c, C_GET_STATUS)) return fmi2Error;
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
    failed = c->mode == M_STEP_FAILED;
    switch (type) {
    case ST_STATUS: *(fmi2Status *)value = failed ? fmi2Discard : fmi2OK; break;
    case ST_REAL: *(fmi2Real *)value = c->time; break;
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
