/* A plain C host of the compiled loop's engine (src/bilateral/cosim/engine/cosim_engine.c), no
 * Python: two fake FMI 2.0 slaves -- a ramp source (y = t + h after a step) and a gain with a
 * status output that refuses a step (fmi2Discard) at a given step -- stepped by bl_cosim_run
 * under Jacobi, checked value by value.  tests/test_cosim_master.py builds it with
 * -fsanitize=address,undefined and runs it.  Prints "ok" and exits 0, else the first difference. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cosim_engine.h"

typedef struct {
    double u, y, k;
    int status, steps, refuse_at;
} Fake;

static int set_real(void *c, const unsigned *vr, size_t n, const double *v) {
    Fake *f = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 0) return 3;
        f->u = v[i];
    }
    return 0;
}
static int get_real(void *c, const unsigned *vr, size_t n, double *v) {
    Fake *f = c;
    for (size_t i = 0; i < n; i++) v[i] = vr[i] == 1 ? f->y : f->u;
    return 0;
}
static int get_int(void *c, const unsigned *vr, size_t n, int *v) {
    Fake *f = c;
    for (size_t i = 0; i < n; i++) v[i] = vr[i] == 2 ? f->status : f->steps;
    return 0;
}
static int source_step(void *c, double t, double h, int last) {
    Fake *f = c;
    (void)last;
    f->y = t + h;
    f->steps++;
    return 0;
}
static int gain_step(void *c, double t, double h, int last) {
    Fake *f = c;
    (void)t, (void)h, (void)last;
    if (f->steps == f->refuse_at) return 2; /* fmi2Discard */
    f->y = f->k * f->u;
    f->steps++;
    if (f->y > 1e9) f->status = 1;
    return 0;
}

#define FAIL(...) do { printf(__VA_ARGS__); printf("\n"); return 1; } while (0)

int main(void) {
    Fake src = {0, 0, 0, 0, 0, -1}, gain = {0, 0, 3.0, 0, 0, 7};
    /* slots: V = [src.y, gain.u (transformed input, recorded), gain.y], VI = [gain.steps, gain.status] */
    double V[3] = {0, 0, 0}, R[16 * 3];
    int VI[2] = {0, 0}, RI[16 * 2];
    unsigned vr_u[1] = {0}, vr_y[1] = {1}, vr_uy[2] = {0, 1}, vr_is[2] = {3, 2};
    int src_of_u[1] = {0};
    double factor[1] = {0.5}, offset[1] = {0.25}, rbuf[1];
    unsigned char transformed[1] = {1};
    size_t status_slot[1] = {1};
    int status_component[1] = {1};
    long long op_ns[7] = {0};
    BLOp ops[6];
    memset(ops, 0, sizeof ops);
    /* Jacobi: set + doStep of each, then each get */
    ops[0] = (BLOp){.kind = BL_DO_STEP, .component = 0, .instance = &src, .fn = (void *)source_step};
    ops[1] = (BLOp){.kind = BL_SET_REAL, .component = 1, .instance = &gain, .fn = (void *)set_real, .n = 1,
                    .vr = vr_u, .src = src_of_u, .factor = factor, .offset = offset, .transformed = transformed,
                    .rbuf = rbuf};
    ops[2] = (BLOp){.kind = BL_DO_STEP, .component = 1, .instance = &gain, .fn = (void *)gain_step};
    ops[3] = (BLOp){.kind = BL_GET_REAL, .component = 0, .instance = &src, .fn = (void *)get_real, .n = 1,
                    .vr = vr_y, .first = 0};
    ops[4] = (BLOp){.kind = BL_GET_REAL, .component = 1, .instance = &gain, .fn = (void *)get_real, .n = 2,
                    .vr = vr_uy, .first = 1};
    ops[5] = (BLOp){.kind = BL_GET_INTEGER, .component = 1, .instance = &gain, .fn = (void *)get_int, .n = 2,
                    .vr = vr_is, .first = 0};
    BLLoop loop = {.ops = ops, .nops = 6, .V = V, .nV = 3, .VI = VI, .nVI = 2, .R = R, .RI = RI,
                   .status_slot = status_slot, .status_component = status_component, .nstatus = 1, .op_ns = op_ns};
    BLStop stop;
    const double t0 = 0.5, h = 0.125;
    if (bl_cosim_abi() != 1) FAIL("abi %d", bl_cosim_abi());
    /* two chunks: steps 0..3 into rows 1..4 (b = -1), then 4..9 from a buffer starting at row 5 */
    if (bl_cosim_run(&loop, 0, 4, t0, h, -1, &stop) != 0 || stop.k != 4) FAIL("chunk 1 stopped at %lld", stop.k);
    for (int k = 0; k < 4; k++) {
        const double *r = R + (k + 1) * 3;
        const int *ri = RI + (k + 1) * 2;
        double y_src = t0 + (double)(k + 1) * h;
        double u_prev = k == 0 ? 0.0 * 0.5 + 0.25 : (t0 + (double)k * h) * 0.5 + 0.25; /* Jacobi: y(t_k) */
        if (r[0] != y_src) FAIL("row %d src.y %.17g != %.17g", k + 1, r[0], y_src);
        if (r[1] != u_prev) FAIL("row %d gain.u %.17g != %.17g", k + 1, r[1], u_prev);
        if (r[2] != 3.0 * u_prev) FAIL("row %d gain.y %.17g", k + 1, r[2]);
        if (ri[0] != k + 1 || ri[1] != 0) FAIL("row %d ints %d %d", k + 1, ri[0], ri[1]);
    }
    /* the gain refuses its 8th step (k = 7): rows 5..7 recorded, the stop names the step and the call */
    if (bl_cosim_run(&loop, 4, 10, t0, h, 4, &stop) != 1) FAIL("chunk 2 did not stop");
    if (stop.k != 7 || stop.component != 1 || stop.what != BL_DO_STEP || stop.status != 2)
        FAIL("stop %lld %d %d %d", stop.k, stop.component, stop.what, stop.status);
    if (RI[2 * 2] != 7 || R[2 * 3] != t0 + 7.0 * h) FAIL("row 7: %d %.17g", RI[4], R[6]);
    /* a status output: non-zero after the step, its row recorded, the stop at k + 1 */
    gain.refuse_at = -1;
    gain.k = 1e12;
    if (bl_cosim_run(&loop, 7, 10, t0, h, 7, &stop) != 1) FAIL("status did not stop");
    if (stop.k != 8 || stop.what != BL_STATUS || stop.status != 1 || stop.component != 1 || RI[1] != 1)
        FAIL("status stop %lld %d %d", stop.k, stop.what, stop.status);
    for (int i = 0; i < 7; i++)
        if (op_ns[i] < 0) FAIL("op_ns[%d] = %lld", i, op_ns[i]);
    printf("ok\n");
    return 0;
}
