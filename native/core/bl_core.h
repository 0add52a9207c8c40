/* The neutral co-simulation core of the bilateral native edition, under both FMI faces.
 *
 * One instance, one calling-sequence state machine, one set of value checks, the fixed step,
 * retuning, the FMU state as one byte block and its serialization: everything an FMU of this
 * project does, in no standard's words.  A face (native/fmi2/bl_fmi2.c, native/fmi3/bl_fmi3.c)
 * maps its standard's API and types onto these functions and gives the core its standard's
 * names (BLFace): the core writes every message with them where the message is made, so an
 * FMI 3.0 FMU refuses what its FMI 2.0 twin refuses, with the same status, in FMI 3.0's words.
 *
 * The rules are the pythonfmu edition's (src/bilateral/fmi/face.py, access.py, fmu_state.py), with the statuses a C FMU
 * can give:
 *
 *   BL_ERROR    invalid argument (NULL, unknown value reference, wrong type, NaN/inf, out of
 *               range, a fixed parameter after initialization) or a call out of sequence; the
 *               refused value is not stored and the instance keeps its mode, so nothing is lost;
 *               a refused set of parameters at exitInitializationMode moves it to `error`
 *   BL_DISCARD  a refused step: a step size other than the fixed one, a refused tunable change,
 *               a divergence; the instance moves to `stepFailed` (setFMUstate, reset, terminate)
 *
 * Errors and warnings always reach the host's logger; debug messages (status OK) only when
 * logging is on, as the Reference-FMUs do.  Every instance is one block from the host's
 * allocator plus the algorithm's state block; there are no globals.
 */
#ifndef BL_CORE_H
#define BL_CORE_H

#include <stddef.h>

#include "bl_model.h"

/* the co-simulation modes (FMI 2.0 section 4.2.4, FMI 3.0 section 4.2), one bit each */
enum {
    BL_M_START_END = 1u << 0,
    BL_M_INSTANTIATED = 1u << 1,
    BL_M_INIT = 1u << 2,
    BL_M_STEP_COMPLETE = 1u << 3,
    BL_M_STEP_IN_PROGRESS = 1u << 4,
    BL_M_STEP_FAILED = 1u << 5,
    BL_M_STEP_CANCELED = 1u << 6,
    BL_M_TERMINATED = 1u << 7,
    BL_M_ERROR = 1u << 8
};
#define BL_N_MODES 9

/* the calls of the calling-sequence table (bl_core.c: where each is allowed) */
enum {
    BL_C_SET_DEBUG_LOGGING, BL_C_FREE_INSTANCE, BL_C_SETUP_EXPERIMENT, BL_C_ENTER_INIT, BL_C_EXIT_INIT,
    BL_C_TERMINATE, BL_C_RESET, BL_C_GET, BL_C_SET, BL_C_GET_STATE, BL_C_SET_STATE, BL_C_FREE_STATE,
    BL_C_STATE_SIZE, BL_C_SERIALIZE, BL_C_DESERIALIZE, BL_C_DIRECTIONAL, BL_C_SET_INPUT_DER,
    BL_C_GET_OUTPUT_DER, BL_C_DO_STEP, BL_C_CANCEL_STEP, BL_C_GET_STATUS, BL_N_CALLS
};

/* What a face tells the core about its standard. */
typedef struct {
    const char *const *calls;  /* [BL_N_CALLS]: the standard's name of each call (in messages) */
    const char *const *modes;  /* [BL_N_MODES]: the standard's name of each mode; NULL: it has none */
    const char *instantiate;   /* the instantiation function's name */
    const char *state_param;   /* the name of the FMU state parameter ("FMUstate", "FMUState") */
    /* hand one message (plain text, no format) to the host: `host` is the face's host data */
    void (*log)(const void *host, const char *instance, int status, const char *category, const char *text);
} BLFace;

/* What the host gives an instance: its allocator and the face's data about it (the host's logger
 * and environment; `size` bytes at `data`, copied into the instance, passed to BLFace.log). */
typedef struct {
    void *(*allocate)(size_t n, size_t size);
    void (*release)(void *p);
    const void *data;
    size_t size;
} BLHost;

/* the log category of a message of `status` (the modelDescription's LogCategories) */
const char *bl_core_category(int status);

/* A new instance of `model` in the mode instantiated, or NULL (the reason logged through the face).
 * `resources`: the resource folder as a file-system path (checked by the face). */
BLInstance *bl_core_instantiate(const BLModel *model, const BLFace *face, const BLHost *host, const char *name,
                                const char *resources, int logging_on);
/* p if it is a live instance made by bl_core_instantiate (best effort: a magic number), else NULL */
BLInstance *bl_core_instance(void *p);
void bl_core_free(BLInstance *c);

/* 1 if `call` is allowed in the instance's mode (named `name`, NULL: the face's name of the call);
 * otherwise the refusal is logged */
int bl_core_allowed(BLInstance *c, int call, const char *name);
/* the face's name of `call` */
const char *bl_core_name(const BLInstance *c, int call);

/* The calls; each returns BL_OK, BL_DISCARD or BL_ERROR, the reason logged. */
int bl_core_set_debug_logging(BLInstance *c, int on, size_t n, const char *const categories[]);
int bl_core_setup_experiment(BLInstance *c, double start, int stop_defined, double stop);
int bl_core_enter_init(BLInstance *c);
int bl_core_exit_init(BLInstance *c);
int bl_core_terminate(BLInstance *c);
int bl_core_reset(BLInstance *c);
int bl_core_do_step(BLInstance *c, double t, double h);
/* `call` (if allowed now) refused: "<name>: <reason>" */
int bl_core_refuse(BLInstance *c, int call, const char *reason);

/* values: before reading, 1 if the getter `name` may read now (the outputs of initialization mode
 * computed from the values set so far), else 0 and the reason logged */
int bl_core_ready_to_get(BLInstance *c, const char *name);
/* the values by value reference (Integer/Boolean/Enumeration values are exact in a double) */
const double *bl_core_values(const BLInstance *c);
/* store one value after the checks; 0 if refused (logged, the value kept) */
int bl_core_set(BLInstance *c, unsigned vr, double x);
double bl_core_time(const BLInstance *c);
/* 1 if the last step was refused (the instance in stepFailed) */
int bl_core_step_failed(const BLInstance *c);

/* the FMU state: one block of the host's allocator, copied whole */
int bl_core_get_state(BLInstance *c, void **state);
int bl_core_set_state(BLInstance *c, const void *state);
int bl_core_free_state(BLInstance *c, void **state);
int bl_core_state_size(BLInstance *c, const void *state, size_t *size);
int bl_core_serialize(BLInstance *c, const void *state, unsigned char bytes[], size_t size);
int bl_core_deserialize(BLInstance *c, const unsigned char bytes[], size_t size, void **state);

/* 1 if `path` names an existing folder; the trailing characters in `separators` are cut off it
 * first (stat() of "dir/" fails on Windows) */
int bl_core_folder(char *path, const char *separators);

/* snprintf whose truncation is intended (messages are cut, never overflow): the length written */
int bl_core_text(char *buf, size_t len, const char *fmt, ...)
#if defined(__GNUC__) || defined(__clang__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

#endif
