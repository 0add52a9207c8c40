/* A minimal FMI 2.0 co-simulation host that builds for every platform the FMUs ship for: Linux
 * (dlopen; gcc, or zig's aarch64-linux-gnu run under qemu-user) and Windows (LoadLibrary; zig's
 * x86_64-windows-gnu run under wine64).  tests/foreign_native.py runs one script in it per
 * platform and compares the answers.  Reals go both ways as the hex of their IEEE-754 bits, never
 * as decimal text: the C runtimes' printf/strtod must not be part of what is compared.
 *
 *   load <id> <binary>                      load an FMU's binary, resolve the fmi2 functions
 *   inst <id> <guid> <resource uri>         fmi2Instantiate (co-simulation, logging off)
 *   setup <id> | enter <id> | exit <id> | terminate <id> | free <id>     -> "= <status>"
 *   setr <id> <vr> <hex> | seti <id> <vr> <n> | setb <id> <vr> <0|1>    -> "= <status>"
 *   getr <id> <vr>... | geti <id> <vr>... | getb <id> <vr>...   -> "= <status> <hex or ints...>"
 *   step <id> <hex t> <hex h>               fmi2DoStep -> "= <status>"
 *
 * The logger prints "log <status> <category> <message>".
 */
#include <inttypes.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

/* the one platform difference: how a shared library is loaded */
#ifdef _WIN32
#include <windows.h>
typedef HMODULE Library;
static Library lib_open(const char *path) { return LoadLibraryA(path); }
static void *lib_sym(Library lib, const char *name) { return (void *)(size_t)GetProcAddress(lib, name); }
static void lib_close(Library lib) { FreeLibrary(lib); }
#else
#include <dlfcn.h>
typedef void *Library;
static Library lib_open(const char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
static void *lib_sym(Library lib, const char *name) { return dlsym(lib, name); }
static void lib_close(Library lib) { dlclose(lib); }
#endif

#define MAX_FMUS 16
#define MAX_VALUES 512

#define HOST_FMI2_FUNCTIONS(F) \
    F(fmi2Instantiate) F(fmi2FreeInstance) F(fmi2SetupExperiment) F(fmi2EnterInitializationMode) \
    F(fmi2ExitInitializationMode) F(fmi2Terminate) F(fmi2SetReal) F(fmi2SetInteger) F(fmi2SetBoolean) \
    F(fmi2GetReal) F(fmi2GetInteger) F(fmi2GetBoolean) F(fmi2DoStep)

typedef struct {
    Library lib;
    fmi2Component c;
#define F(name) name##TYPE *name;
    HOST_FMI2_FUNCTIONS(F)
#undef F
} Fmu;

/* everything the host keeps (one block from main: no globals) */
typedef struct {
    Fmu fmus[MAX_FMUS];
    fmi2ValueReference vr[MAX_VALUES];
    fmi2Real xr[MAX_VALUES];
    fmi2Integer xi[MAX_VALUES];
    char line[1 << 16]; /* a script line may list every output of the loop FMU */
    char *tok[MAX_VALUES + 4];
} Host;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    char text[2048];
    va_list ap;
    (void)env;
    (void)name;
    va_start(ap, message);
    vsnprintf(text, sizeof text, message, ap);
    va_end(ap);
    for (char *p = text; *p; p++)
        if (*p == '\n' || *p == '\r') *p = ' ';
    printf("log %d %s %s\n", (int)status, category ? category : "(null)", text);
}

static void *allocate(size_t n, size_t size) { return calloc(n, size); }

static const fmi2CallbackFunctions CALLBACKS = {logger, allocate, free, NULL, NULL};

static double from_bits(const char *hex) {
    uint64_t u = strtoull(hex, NULL, 16);
    double x;
    memcpy(&x, &u, sizeof x);
    return x;
}

static void print_bits(double x) {
    uint64_t u;
    memcpy(&u, &x, sizeof u);
    printf(" %016" PRIx64, u);
}

static int load(Fmu *f, const char *path) {
    f->lib = lib_open(path);
    if (!f->lib) {
        printf("= load-failed %s\n", path);
        return 1;
    }
#define F(name) \
    if (!(f->name = (name##TYPE *)lib_sym(f->lib, #name))) { printf("= missing %s\n", #name); return 1; }
    HOST_FMI2_FUNCTIONS(F)
#undef F
    printf("= loaded\n");
    return 0;
}

/* one script line (tokens); 0 to go on, else the exit code */
static int run_line(Host *h, int n) {
    char **tok = h->tok;
    Fmu *f;
    if (n < 2) {
        printf("= bad-command\n");
        return 0;
    }
    f = &h->fmus[atoi(tok[1]) % MAX_FMUS];
    if (strcmp(tok[0], "load") == 0 && n >= 3) {
        if (load(f, tok[2])) return 3;
    } else if (strcmp(tok[0], "inst") == 0 && n >= 4) {
        f->c = f->fmi2Instantiate("foreign", fmi2CoSimulation, tok[2], tok[3], &CALLBACKS, fmi2False, fmi2False);
        printf("= %s\n", f->c ? "instance" : "NULL");
        if (!f->c) return 4;
    } else if (strcmp(tok[0], "setup") == 0) {
        printf("= %d\n", (int)f->fmi2SetupExperiment(f->c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    } else if (strcmp(tok[0], "enter") == 0) {
        printf("= %d\n", (int)f->fmi2EnterInitializationMode(f->c));
    } else if (strcmp(tok[0], "exit") == 0) {
        printf("= %d\n", (int)f->fmi2ExitInitializationMode(f->c));
    } else if (strcmp(tok[0], "terminate") == 0) {
        printf("= %d\n", (int)f->fmi2Terminate(f->c));
    } else if (strcmp(tok[0], "free") == 0) {
        f->fmi2FreeInstance(f->c);
        f->c = NULL;
        printf("= freed\n");
    } else if (strcmp(tok[0], "setr") == 0 && n >= 4) {
        fmi2ValueReference vr = (fmi2ValueReference)strtoul(tok[2], NULL, 10);
        fmi2Real x = from_bits(tok[3]);
        printf("= %d\n", (int)f->fmi2SetReal(f->c, &vr, 1, &x));
    } else if ((strcmp(tok[0], "seti") == 0 || strcmp(tok[0], "setb") == 0) && n >= 4) {
        fmi2ValueReference vr = (fmi2ValueReference)strtoul(tok[2], NULL, 10);
        fmi2Integer x = atoi(tok[3]);
        printf("= %d\n", (int)(tok[0][3] == 'i' ? f->fmi2SetInteger(f->c, &vr, 1, &x)
                                                 : f->fmi2SetBoolean(f->c, &vr, 1, &x)));
    } else if ((strcmp(tok[0], "getr") == 0 || strcmp(tok[0], "geti") == 0 || strcmp(tok[0], "getb") == 0)) {
        fmi2ValueReference *vr = h->vr;
        fmi2Real *xr = h->xr;
        fmi2Integer *xi = h->xi;
        int m = n - 2 < MAX_VALUES ? n - 2 : MAX_VALUES;
        char kind = tok[0][3];
        fmi2Status st;
        for (int i = 0; i < m; i++) vr[i] = (fmi2ValueReference)strtoul(tok[i + 2], NULL, 10);
        st = kind == 'r'   ? f->fmi2GetReal(f->c, vr, (size_t)m, xr)
             : kind == 'i' ? f->fmi2GetInteger(f->c, vr, (size_t)m, xi)
                           : f->fmi2GetBoolean(f->c, vr, (size_t)m, xi);
        printf("= %d", (int)st);
        for (int i = 0; i < m && st == fmi2OK; i++) {
            if (kind == 'r') print_bits(xr[i]);
            else printf(" %d", (int)xi[i]);
        }
        printf("\n");
    } else if (strcmp(tok[0], "step") == 0 && n >= 4) {
        printf("= %d\n", (int)f->fmi2DoStep(f->c, from_bits(tok[2]), from_bits(tok[3]), fmi2True));
    } else {
        printf("= bad-command %s\n", tok[0]);
    }
    return 0;
}

int main(int argc, char **argv) {
    int rc = 0;
    Host *h = (Host *)calloc(1, sizeof(Host));
    FILE *in = argc > 1 ? fopen(argv[1], "r") : stdin;
    if (!in || !h) {
        fprintf(stderr, "cannot open %s\n", argc > 1 ? argv[1] : "stdin");
        return 2;
    }
    while (rc == 0 && fgets(h->line, sizeof h->line, in)) {
        int n = 0;
        for (char *s = strtok(h->line, " \t\r\n"); s && n < MAX_VALUES + 4; s = strtok(NULL, " \t\r\n"))
            h->tok[n++] = s;
        if (n == 0 || h->tok[0][0] == '#') continue;
        rc = run_line(h, n);
    }
    for (int i = 0; i < MAX_FMUS; i++)
        if (h->fmus[i].lib) lib_close(h->fmus[i].lib);
    if (in != stdin) fclose(in);
    free(h);
    fflush(stdout);
    return rc;
}
