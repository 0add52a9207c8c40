/* A system of models stepped as one model: the generic co-simulation engine of the native edition.
 *
 * A system holds component instances of BLModel models (each a face's table, called through its
 * hooks directly: no FMI calls, no dlopen), the connections into each component (from a component
 * and value reference to another's) and a Gauss-Seidel order.  It runs as a master with the
 * "gauss-seidel" coupling does (docs/cosim.md):
 *
 * - initialization: every component's values are its declared starts, then the system's start
 *   values, then the system's own parameters (the variables it exposes); then up to N rounds over
 *   the order (N components): each component takes the connected values computed so far and is
 *   built (setup: its sample at t0), until no connected value changes (a component whose inputs
 *   did not change is not built again: the same values give the same build).  So a component
 *   that samples its inputs at the end of initialization sees the loop's values at t0;
 * - a step from t_k = t0 + k h: each component in the order takes its connected inputs (the values
 *   at t_{k+1} of the components before it, at t_k of those after it) and steps by h.
 *
 * The system is itself a BLModel (its generated face calls the bl_system_* functions below with its
 * table), run by the neutral core under the FMI face: calling sequence, checks, logging, fixed step and FMU state
 * come from there.  Its state is ONE pointer-free block: a header, every component's values, then
 * every component's state block, so getFMUstate / setFMUstate are byte copies.  A communication
 * step of the system must be a whole multiple of the components' step h (that many steps of h).
 *
 * This engine knows nothing of the application: what it runs is in the generated table. */
#ifndef BL_SYSTEM_H
#define BL_SYSTEM_H

#include "bl_model.h"

/* one variable of one component */
typedef struct {
    unsigned component, vr;
} BLPort;

/* dst.vr := src.vr (times factor plus offset where transformed; Real only) */
typedef struct {
    BLPort src;
    unsigned dst_vr;
    int transformed;
    double factor, offset;
} BLConnection;

typedef struct {
    const char *name;            /* the component's name in the system (messages: "<name>: ...") */
    const BLModel *model;
    const unsigned *start_vr;    /* the system's start values of its variables */
    const double *start_value;
    unsigned nstarts;
    const BLConnection *inputs;  /* the connections into it */
    unsigned ninputs;
} BLComponent;

typedef struct {
    const BLComponent *components;
    unsigned ncomponents;
    const unsigned *order;       /* the Gauss-Seidel order: every component once */
    const BLPort *ports;         /* per variable of the system (its value reference): what it is */
    unsigned nports;
    const unsigned *outputs;     /* the system's output value references, copied after each step */
    unsigned noutputs;
    unsigned max_nvars;          /* the most variables of one component (the scratch the hooks need) */
    double step;                 /* the components' communication step h */
} BLSystem;

/* The most steps of the components' h one communication step of the system may take (a doStep of
 * the system is that many Gauss-Seidel steps in one call; docs/loop.md).  A longer step is refused
 * at the first doStep with the reason, as one that is not a whole number of them. */
#define BL_SYSTEM_MAX_INNER_STEPS 1000000L

/* The hooks of the system's BLModel, with the system's table; `scratch` holds max_nvars doubles. */
int bl_system_check(const BLSystem *s, const double *v, double *scratch, char *why, size_t why_len);
size_t bl_system_state_size(const BLSystem *s, const double *v, double h, double *scratch);
int bl_system_setup(const BLSystem *s, BLInstance *inst, void *state, double *v, double t0, char *why,
                    size_t why_len);
int bl_system_check_step(const BLSystem *s, BLInstance *inst, const double *v, double h, double *scratch,
                         char *why, size_t why_len);
int bl_system_begin(const BLSystem *s, BLInstance *inst, void *state, double *v, double h, double *scratch,
                    char *why, size_t why_len);
int bl_system_step(const BLSystem *s, BLInstance *inst, void *state, double *v, double t, double h, char *why,
                   size_t why_len);
/* the validate hook: the header, offsets and sizes of the block the layout of bl_system_setup /
 * bl_system_begin gives, each component's values and then its own validate hook on its block */
int bl_system_validate(const BLSystem *s, const double *v, const void *state, size_t size, double h, double *scratch,
                       char *why, size_t why_len);
int bl_system_retune(const BLSystem *s, BLInstance *inst, void *state, double *v, const unsigned char *changed,
                     char *why, size_t why_len);

#endif
