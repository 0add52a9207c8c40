/* A plain C FMI 3.0 co-simulation host: the FMI 3.0 mode of the test host (tests/native/host.c),
 * with no Python in its process.  The same script language, one call per line, one answer per
 * call, so tests/test_native_fmi3.py writes a scenario and reads the answers:
 *
 *   load <id> <binary>                       dlopen an FMU's binary, resolve every fmi3 function used
 *   inst <id> <name> <token|NULL> <path|NULL|EMPTY> <loggingOn> [nologger|eventmode|intermediate]
 *   setup <id> <t0>                          the start time of the next `enter` (FMI 3.0 has no
 *                                            setupExperiment: enterInitializationMode takes it)
 *   enter <id> | exit <id> | terminate <id> | reset <id> | free <id> | freetwice <id> (a host's mistake)
 *   setr <id> <vr> <x> | seti <id> <vr> <n> | sete <id> <vr> <n> | setb <id> <vr> <0|1>
 *                                            Float64, Int32, Int64 (Enumeration), Boolean
 *   getr|geti|gete|getb <id> <vr>...         -> "= <status> <values...>" (%.17g for Float64)
 *   step <id> <t> <h>                        -> "= <status> <terminateSimulation> <lastSuccessfulTime>"
 *   debug <id> <0|1> [category]              fmi3SetDebugLogging
 *   save <id> <slot> | restore <id> <slot> | roundtrip <id> <slot>   FMU state (roundtrip: serialize,
 *                                            free, deserialize into the slot)
 *   nvalues <id> <vr> <n>                    fmi3GetFloat64 of one reference with nValues = n
 *   eventmode <id> | stepmode <id> | float32 <id> <vr>   calls this FMU does not provide
 *   cycles <id> <n> <token> <path>           n instantiate/free cycles -> "= rss_kb_before rss_kb_after"
 *   maps                                     -> "= python" if any libpython is mapped, else "= none"
 *
 * The logger prints "log <id> <status> <category> <message>".
 */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "host_process.h"

#define MAX_FMUS 8
#define MAX_SLOTS 8

typedef struct {
    void *lib;
    fmi3Instance c;
    int id;
    double t0;
    fmi3FMUState slots[MAX_SLOTS];
#define FUNCTIONS(F) \
    F(fmi3InstantiateCoSimulation) F(fmi3FreeInstance) F(fmi3EnterInitializationMode) \
    F(fmi3ExitInitializationMode) F(fmi3Terminate) F(fmi3Reset) F(fmi3SetFloat64) F(fmi3SetInt32) \
    F(fmi3SetInt64) F(fmi3SetBoolean) F(fmi3GetFloat64) F(fmi3GetInt32) F(fmi3GetInt64) F(fmi3GetBoolean) \
    F(fmi3DoStep) F(fmi3SetDebugLogging) F(fmi3GetFMUState) F(fmi3SetFMUState) F(fmi3FreeFMUState) \
    F(fmi3SerializedFMUStateSize) F(fmi3SerializeFMUState) F(fmi3DeserializeFMUState) F(fmi3EnterEventMode) \
    F(fmi3EnterStepMode) F(fmi3GetFloat32) F(fmi3GetVersion)
#define DECLARE(name) name##TYPE *name;
    FUNCTIONS(DECLARE)
#undef DECLARE
} Fmu;

static Fmu fmus[MAX_FMUS];

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    char text[4096];
    snprintf(text, sizeof text, "%s", message ? message : "(null)");
    for (char *p = text; *p; p++)
        if (*p == '\n') *p = ' ';
    printf("log %d %d %s %s\n", env ? ((Fmu *)env)->id : -1, (int)status, category ? category : "(null)", text);
}

static int load(Fmu *f, const char *path) {
    f->lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!f->lib) {
        printf("= dlopen-failed %s\n", dlerror());
        return 1;
    }
#define RESOLVE(name) \
    if (!(f->name = (name##TYPE *)(size_t)dlsym(f->lib, #name))) { printf("= missing %s\n", #name); return 1; }
    FUNCTIONS(RESOLVE)
#undef RESOLVE
    printf("= loaded %s\n", f->fmi3GetVersion());
    return 0;
}

static fmi3Instance instantiate(Fmu *f, const char *name, const char *token, const char *path, int logging,
                                const char *option) {
    fmi3ValueReference required[1] = {0};
    int event_mode = option && strcmp(option, "eventmode") == 0;
    int intermediate = option && strcmp(option, "intermediate") == 0;
    fmi3LogMessageCallback log = option && strcmp(option, "nologger") == 0 ? NULL : logger;
    return f->fmi3InstantiateCoSimulation(name, token, path, fmi3False, logging ? fmi3True : fmi3False,
                                          event_mode ? fmi3True : fmi3False, fmi3False, required,
                                          intermediate ? 1 : 0, f, log, NULL);
}

static void get_values(Fmu *f, char kind, char **tok, int m) {
    fmi3ValueReference vr[64];
    fmi3Float64 xr[64];
    fmi3Int32 xi[64];
    fmi3Int64 xe[64];
    fmi3Boolean xb[64];
    fmi3Status st;
    for (int i = 0; i < m; i++) vr[i] = (fmi3ValueReference)strtoul(tok[i], NULL, 10);
    switch (kind) {
        case 'r': st = f->fmi3GetFloat64(f->c, vr, (size_t)m, xr, (size_t)m); break;
        case 'i': st = f->fmi3GetInt32(f->c, vr, (size_t)m, xi, (size_t)m); break;
        case 'e': st = f->fmi3GetInt64(f->c, vr, (size_t)m, xe, (size_t)m); break;
        default: st = f->fmi3GetBoolean(f->c, vr, (size_t)m, xb, (size_t)m); break;
    }
    printf("= %d", (int)st);
    for (int i = 0; i < m && st == fmi3OK; i++) {
        if (kind == 'r') printf(" %.17g", xr[i]);
        else if (kind == 'i') printf(" %d", (int)xi[i]);
        else if (kind == 'e') printf(" %lld", (long long)xe[i]);
        else printf(" %d", xb[i] ? 1 : 0);
    }
    printf("\n");
}

static fmi3Status set_value(Fmu *f, char kind, const char *vr_text, const char *x) {
    fmi3ValueReference vr = (fmi3ValueReference)strtoul(vr_text, NULL, 10);
    fmi3Float64 r = strtod(x, NULL);
    fmi3Int32 i = (fmi3Int32)atoi(x);
    fmi3Int64 e = (fmi3Int64)strtoll(x, NULL, 10);
    fmi3Boolean b = atoi(x) != 0;
    switch (kind) {
        case 'r': return f->fmi3SetFloat64(f->c, &vr, 1, &r, 1);
        case 'i': return f->fmi3SetInt32(f->c, &vr, 1, &i, 1);
        case 'e': return f->fmi3SetInt64(f->c, &vr, 1, &e, 1);
        default: return f->fmi3SetBoolean(f->c, &vr, 1, &b, 1);
    }
}

int main(int argc, char **argv) {
    char line[8192], *tok[72];
    int n;
    FILE *in = open_script(argc, argv);
    if (!in) return 2;
    while ((n = next_command(in, line, (int)sizeof line, tok, 72)) > 0) {
        Fmu *f;
        f = &fmus[atoi(tok[1]) % MAX_FMUS];
        f->id = atoi(tok[1]) % MAX_FMUS;
        if (strcmp(tok[0], "load") == 0 && n >= 3) {
            if (load(f, tok[2])) return 3;
        } else if (strcmp(tok[0], "inst") == 0 && n >= 6) {
            f->c = instantiate(f, arg_string(tok[2]), arg_string(tok[3]), arg_string(tok[4]), atoi(tok[5]),
                               n >= 7 ? tok[6] : NULL);
            printf("= %s\n", f->c ? "instance" : "NULL");
        } else if (strcmp(tok[0], "setup") == 0) {
            f->t0 = n > 2 ? strtod(tok[2], NULL) : 0.0;
            printf("= 0\n");
        } else if (strcmp(tok[0], "enter") == 0) {
            printf("= %d\n", (int)f->fmi3EnterInitializationMode(f->c, fmi3False, 0.0, f->t0, fmi3False, 0.0));
        } else if (strcmp(tok[0], "exit") == 0) {
            printf("= %d\n", (int)f->fmi3ExitInitializationMode(f->c));
        } else if (strcmp(tok[0], "terminate") == 0) {
            printf("= %d\n", (int)f->fmi3Terminate(f->c));
        } else if (strcmp(tok[0], "reset") == 0) {
            printf("= %d\n", (int)f->fmi3Reset(f->c));
        } else if (strcmp(tok[0], "free") == 0) {
            for (int i = 0; i < MAX_SLOTS; i++)
                if (f->slots[i]) f->fmi3FreeFMUState(f->c, &f->slots[i]);
            f->fmi3FreeInstance(f->c);
            f->c = NULL;
            printf("= freed\n");
        } else if (strcmp(tok[0], "freetwice") == 0) {
            /* a host's mistake: fmi3FreeInstance twice with the same pointer (the FMU's guard must
             * refuse the second call; under valgrind: no "Invalid free") */
            f->fmi3FreeInstance(f->c);
            f->fmi3FreeInstance(f->c);
            f->c = NULL;
            printf("= freed\n");
        } else if (strncmp(tok[0], "set", 3) == 0 && strchr("rieb", tok[0][3]) && tok[0][4] == '\0' && n >= 4) {
            printf("= %d\n", (int)set_value(f, tok[0][3], tok[2], tok[3]));
        } else if (strncmp(tok[0], "get", 3) == 0 && strchr("rieb", tok[0][3]) && tok[0][4] == '\0') {
            get_values(f, tok[0][3], tok + 2, n - 2);
        } else if (strcmp(tok[0], "step") == 0 && n >= 4) {
            fmi3Boolean event = fmi3True, terminate = fmi3True, early = fmi3True;
            fmi3Float64 last = -1.0;
            fmi3Status st = f->fmi3DoStep(f->c, strtod(tok[2], NULL), strtod(tok[3], NULL), fmi3True, &event,
                                          &terminate, &early, &last);
            printf("= %d %d %.17g\n", (int)st, terminate ? 1 : 0, last);
        } else if (strcmp(tok[0], "debug") == 0 && n >= 3) {
            fmi3String cats[1];
            cats[0] = n >= 4 ? tok[3] : NULL;
            printf("= %d\n", (int)f->fmi3SetDebugLogging(f->c, atoi(tok[2]) != 0, n >= 4 ? 1 : 0, cats));
        } else if (strcmp(tok[0], "save") == 0 && n >= 3) {
            printf("= %d\n", (int)f->fmi3GetFMUState(f->c, &f->slots[atoi(tok[2]) % MAX_SLOTS]));
        } else if (strcmp(tok[0], "restore") == 0 && n >= 3) {
            printf("= %d\n", (int)f->fmi3SetFMUState(f->c, f->slots[atoi(tok[2]) % MAX_SLOTS]));
        } else if (strcmp(tok[0], "roundtrip") == 0 && n >= 3) {
            fmi3FMUState *slot = &f->slots[atoi(tok[2]) % MAX_SLOTS];
            size_t size = 0;
            fmi3Byte *bytes;
            fmi3Status st = f->fmi3SerializedFMUStateSize(f->c, *slot, &size);
            bytes = (fmi3Byte *)malloc(size ? size : 1);
            if (st == fmi3OK) st = f->fmi3SerializeFMUState(f->c, *slot, bytes, size);
            if (st == fmi3OK) st = f->fmi3FreeFMUState(f->c, slot);
            if (st == fmi3OK) st = f->fmi3DeserializeFMUState(f->c, bytes, size, slot);
            free(bytes);
            printf("= %d %lu\n", (int)st, (unsigned long)size);
        } else if (strcmp(tok[0], "nvalues") == 0 && n >= 4) {
            fmi3ValueReference vr = (fmi3ValueReference)strtoul(tok[2], NULL, 10);
            fmi3Float64 x[4] = {0};
            size_t m = (size_t)atoi(tok[3]);
            printf("= %d\n", (int)f->fmi3GetFloat64(f->c, &vr, 1, x, m > 4 ? 4 : m));
        } else if (strcmp(tok[0], "eventmode") == 0) {
            printf("= %d\n", (int)f->fmi3EnterEventMode(f->c));
        } else if (strcmp(tok[0], "stepmode") == 0) {
            printf("= %d\n", (int)f->fmi3EnterStepMode(f->c));
        } else if (strcmp(tok[0], "float32") == 0 && n >= 3) {
            fmi3ValueReference vr = (fmi3ValueReference)strtoul(tok[2], NULL, 10);
            fmi3Float32 x = 0.0f;
            printf("= %d\n", (int)f->fmi3GetFloat32(f->c, &vr, 1, &x, 1));
        } else if (strcmp(tok[0], "cycles") == 0 && n >= 5) {
            long before = 0;
            int cycles = atoi(tok[2]);
            for (int i = 0; i < cycles; i++) {
                fmi3Boolean event, terminate, early;
                fmi3Float64 last;
                fmi3Instance c = instantiate(f, "cycle", tok[3], tok[4], 0, NULL);
                if (!c) {
                    printf("= NULL\n");
                    break;
                }
                f->fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0);
                f->fmi3ExitInitializationMode(c);
                f->fmi3DoStep(c, 0.0, 0.002, fmi3True, &event, &terminate, &early, &last);
                f->fmi3Terminate(c);
                f->fmi3FreeInstance(c);
                if (i == cycles / 10) before = rss_kb(); /* after the allocator has warmed up */
            }
            printf("= %ld %ld\n", before, rss_kb());
        } else {
            printf("= bad-command %s\n", tok[0]);
        }
    }
    for (int i = 0; i < MAX_FMUS; i++)
        if (fmus[i].lib) dlclose(fmus[i].lib);
    printf("end\n");
    return 0;
}
