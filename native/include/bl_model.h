/* The interface between the neutral co-simulation core (native/core/bl_core.c, under the FMI 2.0
 * and 3.0 faces native/fmi2/bl_fmi2.c, native/fmi3/bl_fmi3.c) and one model's thin face
 * (native/faces/<Model>.c).
 *
 * The core owns everything of co-simulation: instantiation, the calling sequence, logging, the variable
 * values (one double per value reference; Integer/Boolean/Enumeration values are exact in a
 * double), their checks (finite, min/max, enumeration range, who may set what and when), the
 * fixed communication step and the FMU state.  A face only maps the values to its algorithm's
 * config/inputs/outputs; its algorithm keeps every hidden state in ONE pointer-free block that
 * the core allocates and copies (getFMUstate/setFMUstate/serialization = byte copies).
 *
 * The variable table (BLVar[]) and the value-reference names come from a header generated from
 * the model's single Python declaration (bilateral.build.cgen); nobody writes them by hand.
 */
#ifndef BL_MODEL_H
#define BL_MODEL_H

#include <stddef.h>

#include "bl_repr.h" /* bl_repr(): Python's repr of a float (native/models/plants) */

enum { BL_REAL, BL_INTEGER, BL_BOOLEAN, BL_STRING, BL_ENUMERATION };
enum { BL_PARAMETER, BL_INPUT, BL_OUTPUT };
enum { BL_CONSTANT, BL_FIXED, BL_TUNABLE, BL_DISCRETE, BL_CONTINUOUS };

/* BLVar.flags */
#define BL_HAS_MIN 1u
#define BL_HAS_MAX 2u
#define BL_MIN_EXCLUSIVE 4u
#define BL_MAX_EXCLUSIVE 8u

/* the fmi2Status values, so that faces need no FMI header */
enum { BL_OK, BL_WARNING, BL_DISCARD, BL_ERROR, BL_FATAL };

typedef struct {
    const char *name;
    unsigned char type, causality, variability, flags;
    double start;               /* the declared start value (build-time value where the build sets one) */
    double min, max;            /* valid where flags say so */
    const char *min_text;       /* the bounds as the Python edition prints them ("0.0", "1") */
    const char *max_text;
} BLVar;

typedef struct BLInstance BLInstance;

/* The name of a face's model table: `bl_model`, the one the FMI face runs, unless the face is
 * linked with others into one binary (a system of models, native/system): its generated
 * <Model>_variables.h then names it (bl_model_<Model>) before including this header. */
#ifndef BL_MODEL_SYMBOL
#define BL_MODEL_SYMBOL bl_model
#endif

/* A model's hooks.  Each returns 0 on success; otherwise it writes a reason that names the FMU
 * variable into why[why_len] (the pythonfmu edition's reason where it gives one). */
typedef struct {
    const char *model_name;
    const char *guid;
    const BLVar *vars;
    unsigned nvars;
    int step_vr;                /* parameter the communication step must equal, or -1 */
    /* where the fixed period applies only in some configurations (NULL: always, if step_vr >= 0):
     * 1 and the period in *h if the step is fixed */
    int (*fixed_step)(const double *v, double *h);
    int constant_step;          /* the first step is latched and every later step must equal it */
    /* rules across parameters, checked at exitInitializationMode before setup (may be NULL);
     * the reason is logged as "parameter check: <why>", as the pythonfmu edition words it */
    int (*check)(const double *v, char *why, size_t why_len);
    /* bytes of the algorithm's state block for the parameter values v and the communication
     * step h (0 before the first doStep) */
    size_t (*state_size)(const double *v, double h);
    /* build the algorithm from the parameters in v into state (state_size(v, 0) bytes, zeroed),
     * then take the sample at the start time t0: write the outputs into v */
    int (*setup)(BLInstance *inst, void *state, double *v, double t0, char *why, size_t why_len);
    /* rules that depend on the communication step h, checked at the first doStep (may be NULL):
     * non-zero refuses the step (fmi2Discard, stepFailed); BL_ERROR refuses the argument instead
     * (fmi2Error, the instance unchanged: a step it can never take, e.g. too long) */
    int (*check_step)(BLInstance *inst, const double *v, double h, char *why, size_t why_len);
    /* at the first doStep, after check_step, for a model whose state depends on h (may be NULL):
     * the block is state_size(v, h) bytes (the first bytes kept from setup, the rest zero) */
    int (*begin)(BLInstance *inst, void *state, double *v, double h, char *why, size_t why_len);
    /* advance from t to t + h with the inputs in v held; write the outputs at t + h into v */
    int (*step)(BLInstance *inst, void *state, double *v, double t, double h, char *why, size_t why_len);
    /* apply the tunable parameters flagged in changed[vr] (set after initialization); NULL: refused */
    int (*retune)(BLInstance *inst, void *state, double *v, const unsigned char *changed, char *why,
                  size_t why_len);
    /* 0 if the `size` bytes at `state` are a state block the hooks can run with the values v and
     * the latched communication step h (0 before the first doStep): every index, offset, length
     * and count the algorithm keeps is in range and consistent with the fixed parameters in v.
     * Asked of a restored or deserialized FMU state before it is taken (the core has checked
     * its checksum and v already); the reason names what is wrong.  NULL only for a model with no
     * state block (state_size always 0). */
    int (*validate)(const double *v, const void *state, size_t size, double h, char *why, size_t why_len);
} BLModel;

/* Send a message to the host's logger: status >= BL_WARNING always, BL_OK only when debug
 * logging is on.  printf-style; the core formats it (the host receives plain text). */
void bl_log(BLInstance *inst, int status, const char *fmt, ...)
#if defined(__GNUC__) || defined(__clang__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/* 1 the first time it is called for vr on this instance (then 0): warnings said once */
int bl_first_warning(BLInstance *inst, unsigned vr);

/* Why x is not a valid value of var (finite, min/max as declared), written into buf; NULL if it is. */
const char *bl_check_value(const BLVar *var, double x, char *buf, size_t len);

/* For a model that runs other models through their hooks (native/system/bl_system.c): the
 * instance to pass to the hooks of its component `index` (of `model`, called `name`), made at the
 * first call and freed with inst.  Its messages reach the host's logger as "<name>: <message>"
 * under inst's name and logging settings; bl_first_warning keeps its own flags.  NULL if out of
 * memory. */
BLInstance *bl_sub_instance(BLInstance *inst, unsigned index, const BLModel *model, const char *name);

/* A value of variable var as the Python edition prints it (repr of a float, an int, True/False). */
char *bl_value_text(const BLVar *var, double x, char *buf, size_t len);

#endif
