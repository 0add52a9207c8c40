/* A plain C FMI 2.0 co-simulation host: the judge of "loads in any FMI tool" (no Python in its
 * process).  It reads a script, one call per line, and prints one line per result, so the tests
 * (tests/test_native_*.py) write the scenario and read the answers:
 *
 *   load <id> <binary>                      dlopen an FMU's binary, resolve the fmi2 functions
 *   inst <id> <name> <guid|NULL> <uri|NULL|EMPTY> <loggingOn> [nocallbacks|nologger|noalloc]
 *   setup <id> <t0> | enter <id> | exit <id> | terminate <id> | reset <id> | free <id>
 *   setr <id> <vr> <x> | seti <id> <vr> <n> | setb <id> <vr> <0|1>   (x: any strtod text, nan, inf)
 *   getr <id> <vr>... | geti <id> <vr>...   -> "= <status> <values...>" (%.17g)
 *   step <id> <t> <h>                       -> "= <status>"
 *   debug <id> <0|1> [category]             fmi2SetDebugLogging
 *   save <id> <slot> | restore <id> <slot> | roundtrip <id> <slot>   FMU state (roundtrip: serialize,
 *                                           free, deserialize into the slot)
 *   poke <id> <slot> <byte> <mask>          XOR a byte of a saved state block in memory
 *   flip <id> <slot> <mask> <steps> <t> <h> <checksum at|-1> [stride [from [to]]]   the damaged-state
 *                                           sweep over bytes [from, to) (flip_sweep) -> "accepted ..."
 *                                           lines, "= <counts>"
 *   loop <id> <steps> <h> <vr: yr yr_next y_s y_I enc_s enc_I u_s u_I> <a1 a2 b0 b1 (scan)> <a1 a2 b0 b1
 *        (detector)> <delay> <ref>          a closed loop of the host's own (see run_loop)
 *   cycles <id> <n> <guid> <uri>            n instantiate/free cycles -> "= rss_kb_before rss_kb_after"
 *   threads <id> <n> <steps> <h> <vr...> <p...> <delay> <guid> <uri>   n instances, each its own loop
 *                                           in its own thread -> per thread "= <status> u_s u_I" (last)
 *   maps                                    -> "= python" if any libpython is mapped, else "= none"
 *   bench <id> <n> <h> <vr u_s> <vr u_I> <rows>   n samples (6 setReal + doStep + 2 getReal) on
 *                                           recorded inputs -> "= ns_per_step"
 *
 * Every FMI call's status is printed as "= <status> ..." on its own line; the logger prints
 * "log <instance> <status> <category> <message>".  At the end "allocs <live blocks>".
 */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <pthread.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"
#include "host_process.h"

#define MAX_FMUS 8
#define MAX_SLOTS 8

/* the FMI functions the host calls, once: the Fmu struct's pointers and both loaders */
#define HOST_FMI2_FUNCTIONS(F) \
    F(fmi2Instantiate) F(fmi2FreeInstance) F(fmi2SetupExperiment) F(fmi2EnterInitializationMode) \
    F(fmi2ExitInitializationMode) F(fmi2Terminate) F(fmi2Reset) F(fmi2SetReal) F(fmi2SetInteger) \
    F(fmi2SetBoolean) F(fmi2GetReal) F(fmi2GetInteger) F(fmi2DoStep) F(fmi2SetDebugLogging) \
    F(fmi2GetFMUstate) F(fmi2SetFMUstate) F(fmi2FreeFMUstate) F(fmi2SerializedFMUstateSize) \
    F(fmi2SerializeFMUstate) F(fmi2DeSerializeFMUstate) F(fmi2GetBooleanStatus)

typedef struct {
    void *lib;
    fmi2Component c;
    fmi2FMUstate slots[MAX_SLOTS];
#define F(name) name##TYPE *name;
    HOST_FMI2_FUNCTIONS(F)
#undef F
} Fmu;

static Fmu fmus[MAX_FMUS];
static long live_blocks;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    char text[4096];
    va_list ap;
    (void)env;
    va_start(ap, message);
    vsnprintf(text, sizeof text, message, ap);
    va_end(ap);
    for (char *p = text; *p; p++)
        if (*p == '\n') *p = ' ';
    printf("log %s %d %s %s\n", name ? name : "(null)", (int)status, category ? category : "(null)", text);
}

static void *allocate(size_t n, size_t size) {
    void *p = calloc(n, size);
    if (p) live_blocks++;
    return p;
}

static void release(void *p) {
    if (p) live_blocks--;
    free(p);
}

static const fmi2CallbackFunctions CALLBACKS = {logger, allocate, release, NULL, NULL};
static const fmi2CallbackFunctions NO_LOGGER = {NULL, allocate, release, NULL, NULL};
static const fmi2CallbackFunctions NO_ALLOC = {logger, NULL, release, NULL, NULL};

#ifdef BL_STATIC_FMU
/* one FMU linked into the host (a static executable for another architecture under qemu-user) */
static int load(Fmu *f, const char *path) {
    (void)path;
#define F(name) f->name = name;
    HOST_FMI2_FUNCTIONS(F)
#undef F
    printf("= loaded\n");
    return 0;
}
#define dlclose(lib) ((void)(lib))
#else
static int load(Fmu *f, const char *path) {
    f->lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!f->lib) {
        printf("= dlopen-failed %s\n", dlerror());
        return 1;
    }
#define F(name) \
    if (!(f->name = (name##TYPE *)(size_t)dlsym(f->lib, #name))) { printf("= missing %s\n", #name); return 1; }
    HOST_FMI2_FUNCTIONS(F)
#undef F
    printf("= loaded\n");
    return 0;
}
#endif

/* The host's own closed loop: both axes' plants as the printed difference equation
 * y(k) = -a1 y(k-1) - a2 y(k-2) + b0 u(k-1) + b1 u(k-2) (eq. 4), the measurement delayed by
 * `delay` samples, a 1 rad step reference at sample 50 (ref = 0) or a 0.5 rad, 1 Hz sine (ref = 1).
 * The controller is stepped Gauss-Seidel style after the plants, as the pythonfmu face's
 * docstring describes: the inputs set before doStep(t, h) are the plant's values at t + h. */
static fmi2Status loop_core(Fmu *f, fmi2Component comp, int steps, double h, const fmi2ValueReference vr[8],
                            const double p[8], int delay, int ref, int print, double last[2]) {
    double y[2][3] = {{0}}, u[2][3] = {{0}}, hist[2][256] = {{0}};
    double in[6], out[2];
    fmi2Status st = fmi2OK;
    if (delay > 255) delay = 255;
    for (int k = 0; k <= steps && st == fmi2OK; k++) {
        double t = k * h, yr, yr_next;
        if (ref == 0) {
            yr = k >= 50 ? 1.0 : 0.0;
            yr_next = k + 1 >= 50 ? 1.0 : 0.0;
        } else {
            yr = 0.5 * sin(2.0 * 3.141592653589793 * t);
            yr_next = 0.5 * sin(2.0 * 3.141592653589793 * (t + h));
        }
        for (int a = 0; a < 2; a++) {
            const double *m = p + 4 * a;
            if (k > 0) y[a][0] = -m[0] * y[a][1] - m[1] * y[a][2] + m[2] * u[a][1] + m[3] * u[a][2];
            hist[a][k % 256] = y[a][0];
        }
        in[0] = yr;
        in[1] = yr_next;
        for (int a = 0; a < 2; a++) {
            in[2 + a] = k >= delay ? hist[a][(k - delay) % 256] : 0.0;
            in[4 + a] = y[a][0];
        }
        st = f->fmi2SetReal(comp, vr, 6, in);
        if (st != fmi2OK) break;
        if (k == 0) {
            st = f->fmi2ExitInitializationMode(comp);
        } else {
            st = f->fmi2DoStep(comp, (k - 1) * h, h, fmi2True);
        }
        if (st != fmi2OK) break;
        st = f->fmi2GetReal(comp, vr + 6, 2, out);
        if (print) printf("row %d %.17g %.17g %.17g %.17g\n", k, y[0][0], y[1][0], out[0], out[1]);
        last[0] = out[0];
        last[1] = out[1];
        for (int a = 0; a < 2; a++) {
            y[a][2] = y[a][1];
            y[a][1] = y[a][0];
            u[a][2] = u[a][1];
            u[a][1] = out[a];
        }
    }
    return st;
}

static void run_loop(Fmu *f, int steps, double h, const fmi2ValueReference vr[8], const double p[8], int delay,
                     int ref) {
    double last[2] = {0.0, 0.0};
    printf("= %d\n", (int)loop_core(f, f->c, steps, h, vr, p, delay, ref, 1, last));
}

/* instances in parallel threads, each its own closed loop: they must not interfere */
typedef struct {
    Fmu *f;
    const char *guid, *uri;
    int steps, delay;
    double h, p[8], last[2];
    fmi2ValueReference vr[8];
    fmi2Status st;
} Job;

static void *run_job(void *arg) {
    Job *j = (Job *)arg;
    fmi2Component c = j->f->fmi2Instantiate("thread", fmi2CoSimulation, j->guid, j->uri, &CALLBACKS, fmi2False,
                                            fmi2False);
    j->st = fmi2Error;
    if (!c) return NULL;
    j->f->fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
    j->f->fmi2EnterInitializationMode(c);
    j->st = loop_core(j->f, c, j->steps, j->h, j->vr, j->p, j->delay, 0, 0, j->last);
    j->f->fmi2Terminate(c);
    j->f->fmi2FreeInstance(c);
    return NULL;
}

/* FNV-1a 64 over size bytes, the 8 bytes at `at` taken as zero: the FMU state's checksum (its
 * core, native/core/bl_core.c), so that a damaged block can be made consistent again */
static unsigned long long checksum_of(const unsigned char *b, size_t size, size_t at) {
    unsigned long long h = 14695981039346656037ull;
    for (size_t i = 0; i < size; i++) h = (h ^ (i - at < 8u ? 0u : b[i])) * 1099511628211ull;
    return h;
}

/* The damaged-state sweep: the state in `slot` serialized, then for every `stride`-th byte (of
 * [from, to), default all) a copy
 * with that byte XOR `mask` (its checksum made right again at byte `at` if at >= 0: a consistent
 * but altered block), deserialized, set and stepped `steps` times from time t by h.  Prints
 * "accepted <byte> <step statuses...>" for each block taken and then
 * "= <size> <refused by deserialize> <refused by setFMUstate> <accepted> <final status>": the
 * final status is a doStep from t by h of the instance as the refusals left it (after setting the
 * original state again if a block was taken): it still works. */
static void flip_sweep(Fmu *f, int slot, unsigned mask, int steps, double t, double h, long at, long stride,
                       long from, long to) {
    size_t size = 0;
    unsigned char *orig, *copy;
    long refused_de = 0, refused_set = 0, accepted = 0;
    fmi2FMUstate tmp = NULL;
    if (f->fmi2SerializedFMUstateSize(f->c, f->slots[slot], &size) != fmi2OK) {
        printf("= no-state\n");
        return;
    }
    orig = (unsigned char *)malloc(size);
    copy = (unsigned char *)malloc(size);
    if (!orig || !copy || f->fmi2SerializeFMUstate(f->c, f->slots[slot], (fmi2Byte *)orig, size) != fmi2OK) {
        printf("= no-state\n");
        free(orig), free(copy);
        return;
    }
    if (stride < 1) stride = 1;
    if (from < 0) from = 0;
    if (to < 0 || (size_t)to > size) to = (long)size;
    for (size_t i = (size_t)from; i < (size_t)to; i += (size_t)stride) {
        memcpy(copy, orig, size);
        copy[i] ^= (unsigned char)mask;
        if (at >= 0 && i - (size_t)at >= 8u) {
            unsigned long long sum = checksum_of(copy, size, (size_t)at);
            memcpy(copy + at, &sum, sizeof sum);
        }
        if (f->fmi2DeSerializeFMUstate(f->c, (const fmi2Byte *)copy, size, &tmp) != fmi2OK) {
            refused_de++;
            continue;
        }
        if (f->fmi2SetFMUstate(f->c, tmp) != fmi2OK) {
            refused_set++;
            continue;
        }
        accepted++;
        {
            char st[64] = "";
            for (int k = 0; k < steps && k < 16; k++)
                st[2 * k] = ' ', st[2 * k + 1] = (char)('0' + (int)f->fmi2DoStep(f->c, t + k * h, h, fmi2True));
            printf("accepted %lu%s\n", (unsigned long)i, st); /* after the steps' log lines */
        }
    }
    if (tmp) f->fmi2FreeFMUstate(f->c, &tmp);
    { /* every refusal left the instance as it was: step it from there (the original set again first
       * if a damaged block was taken) */
        int st = accepted ? (int)f->fmi2SetFMUstate(f->c, f->slots[slot]) : 0;
        if (st == 0) st = (int)f->fmi2DoStep(f->c, t, h, fmi2True);
        printf("= %lu %ld %ld %ld %d\n", (unsigned long)size, refused_de, refused_set, accepted, st);
    }
    free(orig);
    free(copy);
}

static double now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec * 1e9 + ts.tv_nsec;
}

int main(int argc, char **argv) {
    char line[8192], *tok[64];
    int n;
    FILE *in = open_script(argc, argv);
    if (!in) return 2;
    while ((n = next_command(in, line, (int)sizeof line, tok, 64)) > 0) {
        Fmu *f;
        f = &fmus[atoi(tok[1]) % MAX_FMUS];
        if (strcmp(tok[0], "load") == 0 && n >= 3) {
            if (load(f, tok[2])) return 3;
        } else if (strcmp(tok[0], "inst") == 0 && n >= 6) {
            const fmi2CallbackFunctions *cb = &CALLBACKS;
            if (n >= 7 && strcmp(tok[6], "nocallbacks") == 0) cb = NULL;
            if (n >= 7 && strcmp(tok[6], "nologger") == 0) cb = &NO_LOGGER;
            if (n >= 7 && strcmp(tok[6], "noalloc") == 0) cb = &NO_ALLOC;
            f->c = f->fmi2Instantiate(arg_string(tok[2]), fmi2CoSimulation, arg_string(tok[3]), arg_string(tok[4]), cb,
                                      fmi2False, atoi(tok[5]));
            printf("= %s\n", f->c ? "instance" : "NULL");
        } else if (strcmp(tok[0], "setup") == 0) {
            printf("= %d\n", (int)f->fmi2SetupExperiment(f->c, fmi2False, 0.0, n > 2 ? strtod(tok[2], NULL) : 0.0,
                                                          fmi2False, 0.0));
        } else if (strcmp(tok[0], "enter") == 0) {
            printf("= %d\n", (int)f->fmi2EnterInitializationMode(f->c));
        } else if (strcmp(tok[0], "exit") == 0) {
            printf("= %d\n", (int)f->fmi2ExitInitializationMode(f->c));
        } else if (strcmp(tok[0], "terminate") == 0) {
            printf("= %d\n", (int)f->fmi2Terminate(f->c));
        } else if (strcmp(tok[0], "reset") == 0) {
            printf("= %d\n", (int)f->fmi2Reset(f->c));
        } else if (strcmp(tok[0], "free") == 0) {
            for (int i = 0; i < MAX_SLOTS; i++)
                if (f->slots[i]) f->fmi2FreeFMUstate(f->c, &f->slots[i]);
            f->fmi2FreeInstance(f->c);
            f->c = NULL;
            printf("= freed\n");
        } else if (strcmp(tok[0], "setr") == 0 && n >= 4) {
            fmi2ValueReference vr = (fmi2ValueReference)strtoul(tok[2], NULL, 10);
            fmi2Real x = strtod(tok[3], NULL);
            printf("= %d\n", (int)f->fmi2SetReal(f->c, &vr, 1, &x));
        } else if ((strcmp(tok[0], "seti") == 0 || strcmp(tok[0], "setb") == 0) && n >= 4) {
            fmi2ValueReference vr = (fmi2ValueReference)strtoul(tok[2], NULL, 10);
            fmi2Integer x = atoi(tok[3]);
            printf("= %d\n", (int)(tok[0][3] == 'i' ? f->fmi2SetInteger(f->c, &vr, 1, &x)
                                                     : f->fmi2SetBoolean(f->c, &vr, 1, &x)));
        } else if (strcmp(tok[0], "getr") == 0 || strcmp(tok[0], "geti") == 0) {
            fmi2ValueReference vr[64];
            fmi2Real xr[64];
            fmi2Integer xi[64];
            int m = n - 2;
            fmi2Status st;
            for (int i = 0; i < m; i++) vr[i] = (fmi2ValueReference)strtoul(tok[i + 2], NULL, 10);
            st = tok[0][3] == 'r' ? f->fmi2GetReal(f->c, vr, (size_t)m, xr) : f->fmi2GetInteger(f->c, vr, (size_t)m, xi);
            printf("= %d", (int)st);
            for (int i = 0; i < m && st == fmi2OK; i++) {
                if (tok[0][3] == 'r') printf(" %.17g", xr[i]);
                else printf(" %d", xi[i]);
            }
            printf("\n");
        } else if (strcmp(tok[0], "step") == 0 && n >= 4) {
            printf("= %d\n", (int)f->fmi2DoStep(f->c, strtod(tok[2], NULL), strtod(tok[3], NULL), fmi2True));
        } else if (strcmp(tok[0], "debug") == 0 && n >= 3) {
            fmi2String cats[1];
            cats[0] = n >= 4 ? tok[3] : NULL;
            printf("= %d\n", (int)f->fmi2SetDebugLogging(f->c, atoi(tok[2]), n >= 4 ? 1 : 0, cats));
        } else if (strcmp(tok[0], "save") == 0 && n >= 3) {
            printf("= %d\n", (int)f->fmi2GetFMUstate(f->c, &f->slots[atoi(tok[2]) % MAX_SLOTS]));
        } else if (strcmp(tok[0], "restore") == 0 && n >= 3) {
            printf("= %d\n", (int)f->fmi2SetFMUstate(f->c, f->slots[atoi(tok[2]) % MAX_SLOTS]));
        } else if (strcmp(tok[0], "roundtrip") == 0 && n >= 3) {
            fmi2FMUstate *slot = &f->slots[atoi(tok[2]) % MAX_SLOTS];
            size_t size = 0;
            fmi2Byte *bytes;
            fmi2Status st = f->fmi2SerializedFMUstateSize(f->c, *slot, &size);
            bytes = (fmi2Byte *)malloc(size ? size : 1);
            if (st == fmi2OK) st = f->fmi2SerializeFMUstate(f->c, *slot, bytes, size);
            if (st == fmi2OK) st = f->fmi2FreeFMUstate(f->c, slot);
            if (st == fmi2OK) st = f->fmi2DeSerializeFMUstate(f->c, bytes, size, slot);
            free(bytes);
            printf("= %d %lu\n", (int)st, (unsigned long)size);
        } else if (strcmp(tok[0], "poke") == 0 && n >= 5) {
            /* a host writing into an FMU state block it holds: byte tok[3] XOR tok[4] */
            unsigned char *b = (unsigned char *)f->slots[atoi(tok[2]) % MAX_SLOTS];
            if (b) b[strtoul(tok[3], NULL, 0)] ^= (unsigned char)strtoul(tok[4], NULL, 0);
            printf("= %s\n", b ? "poked" : "no-state");
        } else if (strcmp(tok[0], "flip") == 0 && n >= 8) {
            flip_sweep(f, atoi(tok[2]) % MAX_SLOTS, (unsigned)strtoul(tok[3], NULL, 0), atoi(tok[4]),
                       strtod(tok[5], NULL), strtod(tok[6], NULL), atol(tok[7]), n >= 9 ? atol(tok[8]) : 1,
                       n >= 10 ? atol(tok[9]) : 0, n >= 11 ? atol(tok[10]) : -1);
        } else if (strcmp(tok[0], "loop") == 0 && n >= 2 + 2 + 8 + 8 + 2) {
            fmi2ValueReference vr[8];
            double p[8];
            for (int i = 0; i < 8; i++) vr[i] = (fmi2ValueReference)strtoul(tok[4 + i], NULL, 10);
            for (int i = 0; i < 8; i++) p[i] = strtod(tok[12 + i], NULL);
            run_loop(f, atoi(tok[2]), strtod(tok[3], NULL), vr, p, atoi(tok[20]), atoi(tok[21]));
        } else if (strcmp(tok[0], "threads") == 0 && n >= 2 + 3 + 8 + 8 + 3) {
            /* threads <id> <nthreads> <steps> <h> <8 vr> <8 plant coefficients> <delay> <guid> <uri> */
            Job jobs[8];
            pthread_t th[8];
            int nt = atoi(tok[2]) > 8 ? 8 : atoi(tok[2]);
            for (int t = 0; t < nt; t++) {
                Job *j = &jobs[t];
                j->f = f;
                j->steps = atoi(tok[3]);
                j->h = strtod(tok[4], NULL);
                for (int i = 0; i < 8; i++) j->vr[i] = (fmi2ValueReference)strtoul(tok[5 + i], NULL, 10);
                for (int i = 0; i < 8; i++) j->p[i] = strtod(tok[13 + i], NULL);
                j->delay = atoi(tok[21]);
                j->guid = tok[22];
                j->uri = tok[23];
                pthread_create(&th[t], NULL, run_job, j);
            }
            for (int t = 0; t < nt; t++) pthread_join(th[t], NULL);
            for (int t = 0; t < nt; t++) printf("= %d %.17g %.17g\n", (int)jobs[t].st, jobs[t].last[0], jobs[t].last[1]);
        } else if (strcmp(tok[0], "cycles") == 0 && n >= 5) {
            long before = 0;
            int cycles = atoi(tok[2]);
            for (int i = 0; i < cycles; i++) {
                fmi2Component c = f->fmi2Instantiate("cycle", fmi2CoSimulation, tok[3], tok[4], &CALLBACKS,
                                                     fmi2False, fmi2False);
                if (!c) {
                    printf("= NULL\n");
                    break;
                }
                f->fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
                f->fmi2EnterInitializationMode(c);
                f->fmi2ExitInitializationMode(c);
                f->fmi2DoStep(c, 0.0, 0.002, fmi2True);
                f->fmi2Terminate(c);
                f->fmi2FreeInstance(c);
                if (i == cycles / 10) before = rss_kb(); /* after the allocator has warmed up */
            }
            printf("= %ld %ld\n", before, rss_kb());
        } else if (strcmp(tok[0], "bench") == 0 && n >= 7) {
            /* n steps of 6 setReal (vr 0..5) + doStep + 2 getReal (tok[4], tok[5]) on the input rows of
             * the file tok[6] (6 values a line), on an FMU the script initialized; after the last row it
             * starts again from the FMU state it had then (not timed; an fmi2Reset would put the script's
             * parameters back to their start values): the cost of one sample of a running loop */
            fmi2ValueReference in_vr[6] = {0, 1, 2, 3, 4, 5}, out_vr[2];
            static double rows[4096][6];
            double y[2], elapsed = 0.0, h = strtod(tok[3], NULL), t = 0.0, t0;
            long steps = atol(tok[2]), done = 0;
            int nrows = 0, ok = 1;
            fmi2FMUstate initialized = NULL;
            FILE *fp = fopen(tok[6], "r");
            out_vr[0] = (fmi2ValueReference)atoi(tok[4]);
            out_vr[1] = (fmi2ValueReference)atoi(tok[5]);
            while (fp && nrows < 4096 && fscanf(fp, "%lf %lf %lf %lf %lf %lf", &rows[nrows][0], &rows[nrows][1],
                                                &rows[nrows][2], &rows[nrows][3], &rows[nrows][4], &rows[nrows][5]) == 6)
                nrows++;
            if (fp) fclose(fp);
            if (f->fmi2GetFMUstate(f->c, &initialized) != fmi2OK) ok = 0;
            while (ok && nrows > 1 && done < steps) {
                if (f->fmi2SetFMUstate(f->c, initialized) != fmi2OK) {
                    ok = 0;
                    break;
                }
                t = 0.0;
                t0 = now_ns();
                for (int k = 1; k < nrows && done < steps; k++, done++) {
                    for (int i = 0; i < 6; i++) f->fmi2SetReal(f->c, &in_vr[i], 1, &rows[k][i]);
                    if (f->fmi2DoStep(f->c, t, h, fmi2True) != fmi2OK) {
                        ok = 0;
                        break;
                    }
                    t += h;
                    f->fmi2GetReal(f->c, &out_vr[0], 1, &y[0]);
                    f->fmi2GetReal(f->c, &out_vr[1], 1, &y[1]);
                }
                elapsed += now_ns() - t0;
            }
            if (initialized) f->fmi2FreeFMUstate(f->c, &initialized);
            if (ok && done > 0) printf("= %.1f\n", elapsed / (double)done);
            else printf("= failed %ld\n", done);
        } else {
            printf("= bad-command %s\n", tok[0]);
        }
    }
    for (int i = 0; i < MAX_FMUS; i++)
        if (fmus[i].lib) dlclose(fmus[i].lib);
    if (in != stdin) fclose(in);
    printf("allocs %ld\n", live_blocks);
    return 0;
}
