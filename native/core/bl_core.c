/* The neutral co-simulation core of the bilateral native edition (see bl_core.h): the instance,
 * the calling sequence, the value checks, the fixed step, retuning and the FMU state, with the
 * names of the standard of the face that made the instance in every message. */
#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "bl_core.h"
#include "bl_repr.h"
#include "bl_fnv1a.h"

#if defined(_WIN32) && !defined(S_ISDIR)
#define S_ISDIR(m) (((m) & _S_IFMT) == _S_IFDIR)
#endif

/* ------------------------------------------------------------------ modes and calling sequence */
#define M_ANY_INSTANCE (BL_M_INSTANTIATED | BL_M_INIT | BL_M_STEP_COMPLETE | BL_M_STEP_IN_PROGRESS \
                        | BL_M_STEP_FAILED | BL_M_STEP_CANCELED | BL_M_TERMINATED | BL_M_ERROR)
#define M_AFTER_INIT (BL_M_INIT | BL_M_STEP_COMPLETE | BL_M_STEP_FAILED | BL_M_STEP_CANCELED | BL_M_TERMINATED \
                      | BL_M_ERROR)
#define M_NOT_IN_STEP (M_ANY_INSTANCE & ~BL_M_STEP_IN_PROGRESS)

/* the co-simulation state machine (FMI 2.0 section 4.2.4; FMI 3.0 section 4.2 has the same
 * transitions under other names): where each call is allowed */
static const unsigned ALLOWED[BL_N_CALLS] = {
    [BL_C_SET_DEBUG_LOGGING] = M_ANY_INSTANCE,
    [BL_C_FREE_INSTANCE] = M_NOT_IN_STEP,
    [BL_C_SETUP_EXPERIMENT] = BL_M_INSTANTIATED,
    [BL_C_ENTER_INIT] = BL_M_INSTANTIATED,
    [BL_C_EXIT_INIT] = BL_M_INIT,
    [BL_C_TERMINATE] = BL_M_STEP_COMPLETE | BL_M_STEP_FAILED,
    [BL_C_RESET] = M_NOT_IN_STEP,
    [BL_C_GET] = M_AFTER_INIT, /* every getter, named by the face */
    [BL_C_SET] = BL_M_INSTANTIATED | BL_M_INIT | BL_M_STEP_COMPLETE,
    [BL_C_GET_STATE] = M_NOT_IN_STEP,
    [BL_C_SET_STATE] = M_NOT_IN_STEP,
    [BL_C_FREE_STATE] = M_NOT_IN_STEP,
    [BL_C_STATE_SIZE] = M_NOT_IN_STEP,
    [BL_C_SERIALIZE] = M_NOT_IN_STEP,
    [BL_C_DESERIALIZE] = M_NOT_IN_STEP,
    [BL_C_DIRECTIONAL] = M_AFTER_INIT,
    [BL_C_SET_INPUT_DER] = BL_M_INSTANTIATED | BL_M_INIT | BL_M_STEP_COMPLETE,
    [BL_C_GET_OUTPUT_DER] = BL_M_STEP_COMPLETE | BL_M_STEP_FAILED | BL_M_STEP_CANCELED | BL_M_TERMINATED | BL_M_ERROR,
    [BL_C_DO_STEP] = BL_M_STEP_COMPLETE,
    [BL_C_CANCEL_STEP] = BL_M_STEP_IN_PROGRESS,
    [BL_C_GET_STATUS] = BL_M_STEP_COMPLETE | BL_M_STEP_IN_PROGRESS | BL_M_STEP_FAILED | BL_M_TERMINATED,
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
    const BLFace *face;
    void *(*allocate)(size_t n, size_t size);
    void (*release)(void *p);
    void *host; /* the face's data about the host (BLHost.data), in the instance's block */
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
/* X(field): the instance's fields a state carries, the same name in BLInstance and SavedState */
#define BL_SAVED_FIELDS(X) \
    X(mode) X(stop_defined) X(first_step_done) X(built) X(dirty) X(retune_pending) \
    X(time) X(start_time) X(stop_time) X(latched_step)

/* Clear a magic number so that a later call with the freed pointer is refused (best effort).  A
 * plain `x->magic = 0; free(x);` is a dead store the optimiser removes (the object's lifetime
 * ends at free); a store through a volatile lvalue is a side effect it must perform (C99
 * 5.1.2.3).  Reading the magic of a freed block is still undefined behaviour and the allocator
 * may reuse the memory: the guard catches the common mistake (free twice, call after free before
 * the memory is reused), it cannot be reliable without a registry of live instances, and a
 * registry would be a global. */
static void clear_magic(uint32_t *magic) { *(volatile uint32_t *)magic = 0; }

/* --------------------------------------------------------------------------------- logging */
int bl_core_text(char *buf, size_t len, const char *fmt, ...) {
    va_list ap;
    int n;
    va_start(ap, fmt);
    n = vsnprintf(buf, len, fmt, ap);
    va_end(ap);
    return n < 0 ? 0 : (size_t)n < len ? n : (int)(len ? len - 1 : 0);
}
const char *bl_core_category(int status) {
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
        j = (size_t)bl_core_text(text, sizeof text, "%s: ", c->name);
        c = c->parent;
    }
    if (!c) return;
    if (status == BL_OK && !(c->logging_on && (c->categories & (1u << CAT_ALL)))) return;
    vsnprintf(text + j, sizeof text - j, fmt, ap);
    c->face->log(c->host, c->name, status, bl_core_category(status), text);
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
    if (var->type == BL_BOOLEAN) bl_core_text(buf, len, "%s", x != 0.0 ? "True" : "False");
    else bl_core_text(buf, len, "%.0f", x);
    return buf;
}


/* ------------------------------------------------------------------------------- helpers */
/* the declared type's name (Integer and Enumeration values share the integer accessors) */
static const char *type_name(int type) {
    switch (type) {
        case BL_REAL: return "Real";
        case BL_BOOLEAN: return "Boolean";
        case BL_STRING: return "String";
        default: return "Integer";
    }
}

static int mode_index(unsigned mode) {
    for (int i = 0; i < BL_N_MODES; i++)
        if (mode == (1u << i)) return i;
    return 0;
}

const char *bl_core_name(const BLInstance *c, int call) { return c->face->calls[call]; }

int bl_core_allowed(BLInstance *c, int call, const char *name) {
    const char *const *modes = c->face->modes;
    char list[256];
    size_t j = 0;
    if (ALLOWED[call] & c->mode) return 1;
    list[0] = '\0';
    for (int i = 0; i < BL_N_MODES; i++) /* the modes the standard has */
        if ((ALLOWED[call] & (1u << i)) && modes[i])
            j += (size_t)bl_core_text(list + j, sizeof list - j, "%s%s", j ? ", " : "", modes[i]);
    bl_log(c, BL_ERROR, "%s is not allowed in mode %s (allowed: %s)", name ? name : bl_core_name(c, call),
           modes[mode_index(c->mode)] ? modes[mode_index(c->mode)] : "?", list);
    return 0;
}

BLInstance *bl_core_instance(void *p) {
    BLInstance *c = (BLInstance *)p;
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

static char *copy_string(void *(*alloc)(size_t, size_t), const char *s) {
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

int bl_core_folder(char *path, const char *separators) {
    struct stat st;
    size_t j = strlen(path);
    while (j > 1 && strchr(separators, path[j - 1])) path[--j] = '\0';
    return stat(path, &st) == 0 && S_ISDIR(st.st_mode);
}

const double *bl_core_values(const BLInstance *c) { return c->v; }
double bl_core_time(const BLInstance *c) { return c->time; }
int bl_core_step_failed(const BLInstance *c) { return c->mode == BL_M_STEP_FAILED; }

/* ---------------------------------------------------------------------------- common calls */
int bl_core_set_debug_logging(BLInstance *c, int on, size_t n, const char *const categories[]) {
    const char *call = bl_core_name(c, BL_C_SET_DEBUG_LOGGING);
    unsigned mask = 0;
    if (!bl_core_allowed(c, BL_C_SET_DEBUG_LOGGING, NULL)) return BL_ERROR;
    if (n > 0 && !categories) {
        bl_log(c, BL_ERROR, "%s: categories is NULL but nCategories = %lu", call, (unsigned long)n);
        return BL_ERROR;
    }
    for (size_t i = 0; i < n; i++) {
        int k = -1;
        for (int j = 0; j < N_CATEGORIES; j++)
            if (categories[i] && strcmp(categories[i], CATEGORIES[j]) == 0) k = j;
        if (k < 0) {
            bl_log(c, BL_ERROR, "%s: unknown log category '%.200s'", call, categories[i] ? categories[i] : "(NULL)");
            return BL_ERROR;
        }
        mask |= 1u << k;
    }
    c->logging_on = on ? 1 : 0;
    c->categories = n == 0 ? (1u << N_CATEGORIES) - 1 : mask;
    return BL_OK;
}

BLInstance *bl_core_instantiate(const BLModel *m, const BLFace *face, const BLHost *host, const char *name,
                                const char *resources, int logging_on) {
    char msg[WHY_LEN];
    const char *shown = (name && *name) ? name : "?";
    BLInstance *c;
    unsigned char *block;
    size_t head, data, nv = m->nvars;
    if (!name || !*name) {
        bl_core_text(msg, sizeof msg, "%s: instanceName must not be NULL or empty", face->instantiate);
        face->log(host->data, shown, BL_ERROR, CATEGORIES[2], msg);
        return NULL;
    }
    /* one block: the instance, the host data, the values, the changed and warned flags */
    head = (sizeof(BLInstance) + 7u) & ~(size_t)7u;
    data = (host->size + 7u) & ~(size_t)7u;
    block = (unsigned char *)host->allocate(1, head + data + nv * sizeof(double) + 2 * nv + 1);
    if (!block) {
        bl_core_text(msg, sizeof msg, "%s: out of memory", face->instantiate);
        face->log(host->data, shown, BL_ERROR, CATEGORIES[2], msg);
        return NULL;
    }
    c = (BLInstance *)block;
    memset(c, 0, sizeof *c);
    c->model = m;
    c->face = face;
    c->allocate = host->allocate;
    c->release = host->release;
    c->host = block + head;
    if (host->size) memcpy(c->host, host->data, host->size);
    c->v = (double *)(block + head + data);
    c->changed = block + head + data + nv * sizeof(double);
    c->warned = c->changed + nv;
    c->name = copy_string(c->allocate, name);
    c->resources = copy_string(c->allocate, resources);
    if (!c->name || !c->resources) {
        bl_core_text(msg, sizeof msg, "%s: out of memory", face->instantiate);
        face->log(host->data, shown, BL_ERROR, CATEGORIES[2], msg);
        if (c->name) c->release(c->name);
        if (c->resources) c->release(c->resources);
        c->release(block);
        return NULL;
    }
    c->magic = INSTANCE_MAGIC;
    c->logging_on = logging_on ? 1 : 0;
    c->categories = (1u << N_CATEGORIES) - 1;
    c->mode = BL_M_INSTANTIATED;
    reset_values(c);
    bl_log(c, BL_OK, "%s: %s, resources in %s", face->instantiate, m->model_name,
           *c->resources ? c->resources : "(none)");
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


void bl_core_free(BLInstance *c) {
    if (!bl_core_allowed(c, BL_C_FREE_INSTANCE, NULL)) return;
    free_state_block(c);
    free_sub_instances(c);
    c->release(c->name);
    c->release(c->resources);
    clear_magic(&c->magic);
    c->release(c);
}

int bl_core_setup_experiment(BLInstance *c, double start, int stop_defined, double stop) {
    if (!bl_core_allowed(c, BL_C_SETUP_EXPERIMENT, NULL)) return BL_ERROR;
    if (!isfinite(start) || (stop_defined && !(isfinite(stop) && stop >= start))) {
        char a[32], b[32];
        bl_log(c, BL_ERROR, "%s: start time %s / stop time %s: times must be finite and stop >= start",
               bl_core_name(c, BL_C_SETUP_EXPERIMENT), bl_repr(a, sizeof a, start), bl_repr(b, sizeof b, stop));
        return BL_ERROR;
    }
    c->time = c->start_time = start;
    c->stop_defined = stop_defined ? 1 : 0;
    c->stop_time = stop;
    return BL_OK;
}

int bl_core_enter_init(BLInstance *c) {
    if (!bl_core_allowed(c, BL_C_ENTER_INIT, NULL)) return BL_ERROR;
    c->mode = BL_M_INIT;
    return BL_OK;
}

/* setup(): a fresh state block for the current parameters, the sample at the start time */
static int build(BLInstance *c) {
    const BLModel *m = c->model;
    size_t size;
    c->why[0] = '\0';
    if (m->check && m->check(c->v, c->why, sizeof c->why) != 0) {
        char reason[WHY_LEN];
        memcpy(reason, c->why, sizeof reason);
        bl_core_text(c->why, sizeof c->why, "parameter check: %s", reason);
        c->built = 0;
        return 0;
    }
    size = m->state_size(c->v, 0.0);
    if (size != c->state_size || !c->state) {
        free_state_block(c);
        c->state = allocate(c, size);
        if (!c->state) {
            bl_core_text(c->why, sizeof c->why, "out of memory (%lu bytes of state)", (unsigned long)size);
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

int bl_core_exit_init(BLInstance *c) {
    const char *call = bl_core_name(c, BL_C_EXIT_INIT);
    if (!bl_core_allowed(c, BL_C_EXIT_INIT, NULL)) return BL_ERROR;
    if (!build(c)) {
        bl_log(c, BL_ERROR, "%s: %s%s", call,
               strncmp(c->why, "parameter check: ", 17) ? "model setup refused the parameters: " : "", c->why);
        c->mode = BL_M_ERROR;
        return BL_ERROR;
    }
    c->mode = BL_M_STEP_COMPLETE;
    bl_log(c, BL_OK, "%s: %s built (%lu bytes of state)", call, c->model->model_name, (unsigned long)c->state_size);
    return BL_OK;
}

int bl_core_terminate(BLInstance *c) {
    if (!bl_core_allowed(c, BL_C_TERMINATE, NULL)) return BL_ERROR;
    c->mode = BL_M_TERMINATED;
    return BL_OK;
}

int bl_core_reset(BLInstance *c) {
    if (!bl_core_allowed(c, BL_C_RESET, NULL)) return BL_ERROR;
    free_state_block(c);
    reset_values(c);
    c->mode = BL_M_INSTANTIATED;
    return BL_OK;
}

int bl_core_refuse(BLInstance *c, int call, const char *reason) {
    if (bl_core_allowed(c, call, NULL)) bl_log(c, BL_ERROR, "%s: %s", bl_core_name(c, call), reason);
    return BL_ERROR;
}

/* ---------------------------------------------------------------------------- value access */
/* outputs read in initialization mode are computed from the values set so far */
int bl_core_ready_to_get(BLInstance *c, const char *name) {
    if (!bl_core_allowed(c, BL_C_GET, name)) return 0;
    if (c->mode == BL_M_INIT && c->dirty && !build(c)) {
        bl_log(c, BL_ERROR, "%s: the outputs cannot be computed: %s", name, c->why);
        return 0;
    }
    return 1;
}

/* why `x` is not a valid value of var (the pythonfmu edition's Var.check_value), or NULL */
static const char *check_value(const BLVar *var, double x, char *buf, size_t len) {
    char t[40];
    if (var->type == BL_REAL) {
        if (isnan(x)) return "NaN is not a valid value";
        if (isinf(x)) { bl_core_text(buf, len, "%s is not finite", bl_repr(t, sizeof t, x)); return buf; }
    }
    if (var->flags & BL_HAS_MIN) {
        if ((var->flags & BL_MIN_EXCLUSIVE) && !(x > var->min)) { bl_core_text(buf, len, "must be > %s", var->min_text); return buf; }
        if (!(var->flags & BL_MIN_EXCLUSIVE) && !(x >= var->min)) { bl_core_text(buf, len, "must be >= %s", var->min_text); return buf; }
    }
    if (var->flags & BL_HAS_MAX) {
        if ((var->flags & BL_MAX_EXCLUSIVE) && !(x < var->max)) { bl_core_text(buf, len, "must be < %s", var->max_text); return buf; }
        if (!(var->flags & BL_MAX_EXCLUSIVE) && !(x <= var->max)) { bl_core_text(buf, len, "must be <= %s", var->max_text); return buf; }
    }
    return NULL;
}

const char *bl_check_value(const BLVar *var, double x, char *buf, size_t len) { return check_value(var, x, buf, len); }

int bl_core_set(BLInstance *c, unsigned vr, double x) {
    const BLVar *var = &c->model->vars[vr];
    char reason[256], shown[40], kept[40];
    const char *why = NULL;
    if (var->causality == BL_OUTPUT) why = "it is an output and cannot be set";
    else if (c->mode == BL_M_STEP_COMPLETE && var->causality == BL_PARAMETER && var->variability != BL_TUNABLE) {
        bl_core_text(reason, sizeof reason, "%s is a fixed parameter; it cannot be changed after initialization "
                 "(it stays %s)", var->name, bl_value_text(var, c->v[vr], kept, sizeof kept));
        why = reason;
    } else why = check_value(var, x, reason, sizeof reason);
    if (why) {
        bl_log(c, BL_ERROR, "%s = %s refused: %s", var->name, bl_value_text(var, x, shown, sizeof shown), why);
        return 0;
    }
    c->v[vr] = x;
    if (c->mode == BL_M_STEP_COMPLETE) {
        if (var->causality == BL_PARAMETER) c->changed[vr] = 1, c->retune_pending = 1;
    } else {
        c->dirty = 1;
    }
    return 1;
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
#define BL_SAVE(f) s->f = c->f;
    BL_SAVED_FIELDS(BL_SAVE)
#undef BL_SAVE
    s->pad = 0;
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

#define STEP_MODES (BL_M_STEP_COMPLETE | BL_M_STEP_FAILED | BL_M_STEP_CANCELED | BL_M_TERMINATED)

/* Why the whole block s (aligned, its header checked by valid_state) cannot be taken, or NULL:
 * the checksum, then every field the core keeps, the values, the pending changes and, where the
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
    if (mode_index(s->mode) == 0 && s->mode != BL_M_START_END) return "its mode is not one mode";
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
                bl_core_text(why, why_len, "its value of %s is not a valid %s", var->name, type_name(var->type));
                return why;
            }
        }
        if (var->causality != BL_OUTPUT) {
            const char *bad = check_value(var, x, reason, sizeof reason);
            if (bad) {
                bl_core_text(why, why_len, "its value of %s is refused: %s", var->name, bad);
                return why;
            }
        }
        if (changed[i] > 1 || (changed[i] && (!s->retune_pending || var->causality != BL_PARAMETER ||
                                              var->variability != BL_TUNABLE)))
            return "its pending parameter changes are not consistent";
    }
    for (size_t i = nv; i < ((nv + 7u) & ~(size_t)7u); i++)
        if (changed[i]) return "a reserved byte after its pending changes is not zero";
    if (s->mode == BL_M_STEP_COMPLETE) { /* the block the next doStep runs */
        if (!m->validate) {
            if (s->state_size) return "it holds a state block, but this model keeps none";
        } else if (m->validate(v, block, (size_t)s->state_size, s->first_step_done ? s->latched_step : 0.0, reason,
                               sizeof reason) != 0) {
            bl_core_text(why, why_len, "its %s state is refused: %s", m->model_name, reason);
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

int bl_core_get_state(BLInstance *c, void **state) {
    const char *call = bl_core_name(c, BL_C_GET_STATE), *param = c->face->state_param;
    SavedState *s;
    size_t size;
    if (!bl_core_allowed(c, BL_C_GET_STATE, NULL)) return BL_ERROR;
    if (!state) {
        bl_log(c, BL_ERROR, "%s: %s is NULL", call, param);
        return BL_ERROR;
    }
    size = saved_size(c);
    s = (SavedState *)*state;
    if (s && (s->magic != STATE_MAGIC || s->total != size)) { /* not reusable: a new block */
        if (s->magic != STATE_MAGIC) {
            bl_log(c, BL_ERROR, "%s: *%s is not a state of this FMU", call, param);
            return BL_ERROR;
        }
        clear_magic(&s->magic);
        c->release(s);
        s = NULL;
    }
    if (!s) s = (SavedState *)allocate(c, size);
    if (!s) {
        *state = NULL;
        bl_log(c, BL_ERROR, "%s: out of memory", call);
        return BL_ERROR;
    }
    save_into(c, s);
    *state = s;
    return BL_OK;
}

int bl_core_set_state(BLInstance *c, const void *state) {
    const char *call = bl_core_name(c, BL_C_SET_STATE);
    const SavedState *s = (const SavedState *)state;
    const unsigned char *p;
    size_t nv;
    if (!bl_core_allowed(c, BL_C_SET_STATE, NULL)) return BL_ERROR;
    if (!s) {
        bl_log(c, BL_ERROR, "%s: %s is NULL", call, c->face->state_param);
        return BL_ERROR;
    }
    /* the whole block checked before anything of the instance changes: refused, it keeps its state */
    if (!whole_state(c, s, call)) return BL_ERROR;
    nv = c->model->nvars;
    if (s->state_size != c->state_size || !c->state) {
        void *block = allocate(c, (size_t)s->state_size);
        if (!block) {
            bl_log(c, BL_ERROR, "%s: out of memory", call);
            return BL_ERROR;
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
#define BL_RESTORE(f) c->f = s->f;
    BL_SAVED_FIELDS(BL_RESTORE)
#undef BL_RESTORE
    return BL_OK;
}

int bl_core_free_state(BLInstance *c, void **state) {
    SavedState *s;
    if (!bl_core_allowed(c, BL_C_FREE_STATE, NULL)) return BL_ERROR;
    if (!state || !*state) return BL_OK;
    s = (SavedState *)*state;
    if (s->magic != STATE_MAGIC) {
        bl_log(c, BL_ERROR, "%s: not a state of this FMU", bl_core_name(c, BL_C_FREE_STATE));
        return BL_ERROR;
    }
    clear_magic(&s->magic);
    c->release(s);
    *state = NULL;
    return BL_OK;
}

int bl_core_state_size(BLInstance *c, const void *state, size_t *size) {
    const SavedState *s = (const SavedState *)state;
    if (!bl_core_allowed(c, BL_C_STATE_SIZE, NULL)) return BL_ERROR;
    if (!size || !s || !valid_state(c, s, s->magic == STATE_MAGIC ? (size_t)s->total : 0,
                                    bl_core_name(c, BL_C_STATE_SIZE)))
        return BL_ERROR;
    *size = (size_t)s->total;
    return BL_OK;
}

int bl_core_serialize(BLInstance *c, const void *state, unsigned char bytes[], size_t size) {
    const char *call = bl_core_name(c, BL_C_SERIALIZE);
    const SavedState *s = (const SavedState *)state;
    if (!bl_core_allowed(c, BL_C_SERIALIZE, NULL)) return BL_ERROR;
    if (!s || !valid_state(c, s, s->magic == STATE_MAGIC ? (size_t)s->total : 0, call)) return BL_ERROR;
    if (!bytes) {
        bl_log(c, BL_ERROR, "%s: serializedState is NULL (a buffer of %lu bytes is needed)", call,
               (unsigned long)s->total);
        return BL_ERROR;
    }
    if (size < s->total) {
        bl_log(c, BL_ERROR, "%s: the buffer of %lu bytes is too small (%lu needed)", call, (unsigned long)size,
               (unsigned long)s->total);
        return BL_ERROR;
    }
    memcpy(bytes, s, (size_t)s->total);
    return BL_OK;
}

int bl_core_deserialize(BLInstance *c, const unsigned char bytes[], size_t size, void **state) {
    const char *call = bl_core_name(c, BL_C_DESERIALIZE);
    SavedState head, *s;
    if (!bl_core_allowed(c, BL_C_DESERIALIZE, NULL)) return BL_ERROR;
    if (!state || !bytes || size < sizeof head) {
        if (!state) bl_log(c, BL_ERROR, "%s: %s is NULL", call, c->face->state_param);
        else bl_log(c, BL_ERROR, "%s: not a state of this FMU", call);
        return BL_ERROR;
    }
    memcpy(&head, bytes, sizeof head); /* the bytes may be unaligned */
    if (!valid_state(c, &head, size, call)) return BL_ERROR;
    s = (SavedState *)allocate(c, size);
    if (!s) {
        bl_log(c, BL_ERROR, "%s: out of memory", call);
        return BL_ERROR;
    }
    memcpy(s, bytes, size);
    if (!whole_state(c, s, call)) { /* refused: *state as it was */
        clear_magic(&s->magic);
        c->release(s);
        return BL_ERROR;
    }
    if (*state && ((SavedState *)*state)->magic == STATE_MAGIC) bl_core_free_state(c, state);
    *state = s;
    return BL_OK;
}

/* ------------------------------------------------------------------------- co-simulation */
static int refuse_step(BLInstance *c, const char *reason) {
    char t[40];
    bl_log(c, BL_DISCARD, "%s at t = %s refused: %s", bl_core_name(c, BL_C_DO_STEP), bl_repr(t, sizeof t, c->time),
           reason);
    c->mode = BL_M_STEP_FAILED;
    return BL_DISCARD;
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

int bl_core_do_step(BLInstance *c, double t, double h) {
    const char *call = bl_core_name(c, BL_C_DO_STEP);
    const BLModel *m;
    char a[40], b[40], d[40], reason[WHY_LEN + 64];
    if (!bl_core_allowed(c, BL_C_DO_STEP, NULL)) return BL_ERROR;
    m = c->model;
    if (!(isfinite(h) && h > 0.0)) {
        bl_log(c, BL_ERROR, "%s at t = %s refused: communication step size %s must be > 0", call,
               bl_repr(a, sizeof a, c->time), bl_repr(b, sizeof b, h));
        return BL_ERROR;
    }
    if (!isfinite(t) || !close_to(t, c->time)) {
        bl_log(c, BL_ERROR, "%s at t = %s refused: communication point %s does not match the FMU time %s", call,
               bl_repr(a, sizeof a, c->time), bl_repr(b, sizeof b, t), bl_repr(d, sizeof d, c->time));
        return BL_ERROR;
    }
    if (!c->first_step_done) {
        if (m->check_step) {
            int rc = m->check_step(c, c->v, h, c->why, sizeof c->why);
            if (rc == BL_ERROR) { /* an argument it can never take: refused, the instance unchanged */
                bl_log(c, BL_ERROR, "%s at t = %s refused: %s", call, bl_repr(a, sizeof a, c->time), c->why);
                return BL_ERROR;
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
                bl_core_text(reason, sizeof reason, "communication step %s s differs from the fixed sample period %s = %s s",
                         bl_repr(a, sizeof a, h), m->step_vr >= 0 ? m->vars[m->step_vr].name : "of this model",
                         bl_repr(b, sizeof b, ref));
            else
                bl_core_text(reason, sizeof reason, "communication step %s s differs from the first step %s s; this "
                         "model needs a constant step", bl_repr(a, sizeof a, h), bl_repr(b, sizeof b, ref));
            return refuse_step(c, reason);
        }
    }
    if (c->retune_pending) {
        c->retune_pending = 0;
        if (!m->retune) {
            bl_core_text(c->why, sizeof c->why, "parameters cannot be changed while running");
        }
        if (!m->retune || m->retune(c, c->state, c->v, c->changed, c->why, sizeof c->why) != 0) {
            memset(c->changed, 0, m->nvars);
            bl_core_text(reason, sizeof reason, "tunable parameter change refused: %s", c->why);
            return refuse_step(c, reason);
        }
        memset(c->changed, 0, m->nvars);
    }
    if (m->step(c, c->state, c->v, t, h, c->why, sizeof c->why) != 0) return refuse_step(c, c->why);
    c->time = t + h;
    return BL_OK;
}

