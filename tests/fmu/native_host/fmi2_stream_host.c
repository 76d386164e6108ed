/* A minimal FMI 2.0 co-simulation master for native (Python-free) FMUs, used by the
 * tests and the benchmark.  Loads the binary with dlopen, no other library involved.
 *
 * usage: fmi2_stream_host <binary.so> <guid> <vr_in> <vr_out1,vr_out2,...> run
 *          reads "h u" per line from stdin: sets the input to u [N], steps by h [s],
 *          prints the outputs after each step (%.17g); a refused step prints "discard"
 *        fmi2_stream_host <binary.so> <guid> <vr_in[,vr_in2]> <vr_outs> bench <steps> <h> [<u0> <amp>]
 *          steps with u = u0 + amp sin(0.01 k) (default 0 and 1e5 N) on every input: setReal + doStep +
 *          getReal per step; prints "ns_per_step <value>" (median of 5 repetitions)
 *        fmi2_stream_host <binary.so> <guid> <vr_in> <vr_outs> abuse <vr_param> <value>
 *          wrong calls in a row, two instances, states left unfreed; prints each status;
 *          exit 0 if every status is the expected one
 * Messages of the FMU go to stderr. */
#define _POSIX_C_SOURCE 199309L
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

typedef void *fmi2Component;
typedef unsigned int fmi2ValueReference;
typedef int fmi2Status;
typedef struct {
    void (*logger)(void *, const char *, fmi2Status, const char *, const char *, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, fmi2Status);
    void *componentEnvironment;
} fmi2CallbackFunctions;

static void logger(void *env, const char *name, fmi2Status status, const char *category, const char *message, ...) {
    va_list args;
    (void)env;
    va_start(args, message);
    fprintf(stderr, "[%d %s] %s: ", status, category, name);
    vfprintf(stderr, message, args);
    fprintf(stderr, "\n");
    va_end(args);
}

static void *lib;
static void *sym(const char *name) {
    void *f = dlsym(lib, name);
    if (!f) { fprintf(stderr, "missing %s\n", name); exit(3); }
    return f;
}

static fmi2Component (*instantiate)(const char *, int, const char *, const char *, const fmi2CallbackFunctions *, int, int);
static fmi2Status (*setup)(fmi2Component, int, double, double, int, double);
static fmi2Status (*enter)(fmi2Component);
static fmi2Status (*exit_)(fmi2Component);
static fmi2Status (*set_real)(fmi2Component, const fmi2ValueReference *, size_t, const double *);
static fmi2Status (*get_real)(fmi2Component, const fmi2ValueReference *, size_t, double *);
static fmi2Status (*do_step)(fmi2Component, double, double, int);
static fmi2Status (*terminate)(fmi2Component);
static fmi2Status (*reset)(fmi2Component);
static void (*free_instance)(fmi2Component);
static fmi2Status (*get_state)(fmi2Component, void **);
static fmi2Status (*set_state)(fmi2Component, void *);
static fmi2Status (*free_state)(fmi2Component, void **);
static fmi2Status (*state_size)(fmi2Component, void *, size_t *);
static fmi2Status (*serialize)(fmi2Component, void *, char *, size_t);
static fmi2Status (*deserialize)(fmi2Component, const char *, size_t, void **);

static fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
static int failures = 0;

static void expect(const char *what, fmi2Status got, fmi2Status want) {
    printf("%s %d%s\n", what, got, got == want ? "" : " UNEXPECTED");
    if (got != want) failures++;
}

static fmi2Component start(const char *name, const char *guid) {
    fmi2Component c = instantiate(name, 1, guid, "file:///nonexistent", &callbacks, 0, 0);
    if (!c) { fprintf(stderr, "fmi2Instantiate failed\n"); exit(4); }
    if (setup(c, 0, 0.0, 0.0, 0, 0.0) || enter(c) || exit_(c)) { fprintf(stderr, "initialisation failed\n"); exit(5); }
    return c;
}

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

static int compare(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

int main(int argc, char **argv) {
    fmi2ValueReference vr_in, vr_ins[16], vr_out[16];
    size_t n_out = 0, n_in = 0, j;
    char *list, *tok;
    if (argc < 6) { fprintf(stderr, "wrong arguments\n"); return 2; }
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "dlopen: %s\n", dlerror()); return 3; }
    instantiate = sym("fmi2Instantiate"); setup = sym("fmi2SetupExperiment");
    enter = sym("fmi2EnterInitializationMode"); exit_ = sym("fmi2ExitInitializationMode");
    set_real = sym("fmi2SetReal"); get_real = sym("fmi2GetReal"); do_step = sym("fmi2DoStep");
    terminate = sym("fmi2Terminate"); reset = sym("fmi2Reset"); free_instance = sym("fmi2FreeInstance");
    get_state = sym("fmi2GetFMUstate"); set_state = sym("fmi2SetFMUstate"); free_state = sym("fmi2FreeFMUstate");
    state_size = sym("fmi2SerializedFMUstateSize"); serialize = sym("fmi2SerializeFMUstate");
    deserialize = sym("fmi2DeSerializeFMUstate");
    for (tok = strtok(argv[3], ","); tok && n_in < 16; tok = strtok(NULL, ",")) vr_ins[n_in++] = atoi(tok);
    if (n_in == 0) { fprintf(stderr, "no input value reference\n"); return 2; }
    vr_in = vr_ins[0];
    list = argv[4];
    for (tok = strtok(list, ","); tok && n_out < 16; tok = strtok(NULL, ",")) vr_out[n_out++] = atoi(tok);

    if (strcmp(argv[5], "run") == 0) {
        fmi2Component c = start("run", argv[2]);
        double h, u, t = 0.0, y[16];
        while (scanf("%lf %lf", &h, &u) == 2) {
            fmi2Status s;
            size_t k;
            set_real(c, &vr_in, 1, &u);
            s = do_step(c, t, h, 1);
            if (s != 0) { printf("discard %d\n", s); continue; }
            t += h;
            if (get_real(c, vr_out, n_out, y)) { fprintf(stderr, "getReal failed\n"); return 6; }
            for (k = 0; k < n_out; k++) printf(k ? " %.17g" : "%.17g", y[k]);
            printf("\n");
        }
        terminate(c);
        free_instance(c);
        return 0;
    }
    if (strcmp(argv[5], "bench") == 0 && (argc == 8 || argc == 10)) {
        long steps = atol(argv[6]), k;
        double h = atof(argv[7]), us[16], y[16], times[5], sink = 0.0;
        double u0 = argc == 10 ? atof(argv[8]) : 0.0, amp = argc == 10 ? atof(argv[9]) : 1e5;
        int rep;
        fmi2Component c = start("bench", argv[2]);
        for (rep = 0; rep < 5; rep++) {
            double t0 = now(), t = 0.0;
            for (k = 0; k < steps; k++) {
                double u = u0 + amp * sin(0.01 * (double)k);
                for (j = 0; j < n_in; j++) us[j] = u;
                set_real(c, vr_ins, n_in, us);
                do_step(c, t, h, 1);
                get_real(c, vr_out, n_out, y);
                sink += y[0];
                t += h;
            }
            times[rep] = (now() - t0) / (double)steps;
            reset(c);
            setup(c, 0, 0.0, 0.0, 0, 0.0); enter(c); exit_(c);
        }
        qsort(times, 5, sizeof times[0], compare);
        printf("ns_per_step %.1f\nchecksum %g\n", 1e9 * times[2], sink);
        terminate(c);
        free_instance(c);
        return 0;
    }
    if (strcmp(argv[5], "abuse") == 0 && argc == 8) {
        fmi2ValueReference vr_param = (fmi2ValueReference)atoi(argv[6]), bad = 100000;
        double value = atof(argv[7]), other = value * 2.0 + 1.0, nan_ = NAN, force = 1e5, y[16], y2[16];
        char garbage[64], *buffer;
        void *state = NULL, *leaked = NULL, *restored = NULL;
        size_t size = 0;
        fmi2Component a, b;
        a = instantiate("a", 1, argv[2], "", &callbacks, 0, 1);
        if (!a) { fprintf(stderr, "instantiate a failed\n"); return 4; }
        expect("doStep_before_init", do_step(a, 0.0, 1e-4, 1), 3);
        expect("getReal_instantiated", get_real(a, vr_out, 1, y), 3);
        expect("setReal_unknown_vr", set_real(a, &bad, 1, &force), 3);
        expect("setReal_unknown_vr_again", set_real(a, &bad, 1, &force), 3);
        expect("set_fixed_param_other", set_real(a, &vr_param, 1, &other), 3);
        expect("set_fixed_param_same", set_real(a, &vr_param, 1, &value), 0);
        expect("exitInit_before_enter", exit_(a), 3);
        expect("setup", setup(a, 0, 0.0, 0.0, 0, 0.0), 0);
        expect("enterInit", enter(a), 0);
        expect("enterInit_twice", enter(a), 3);
        expect("exitInit", exit_(a), 0);
        expect("setReal_force", set_real(a, &vr_in, 1, &force), 0);
        expect("doStep", do_step(a, 0.0, 1e-4, 1), 0);
        expect("getFMUstate", get_state(a, &state), 0);
        expect("getFMUstate_leaked", get_state(a, &leaked), 0);
        expect("setReal_nan", set_real(a, &vr_in, 1, &nan_), 0);
        expect("doStep_nan", do_step(a, 1e-4, 1e-4, 1), 2);
        expect("doStep_nan_again", do_step(a, 1e-4, 1e-4, 1), 2);
        expect("doStep_zero_step", do_step(a, 1e-4, 0.0, 1), 2);
        expect("setReal_force_again", set_real(a, &vr_in, 1, &force), 0);
        expect("stateSize", state_size(a, state, &size), 0);
        buffer = (char *)malloc(size);
        expect("serialize", serialize(a, state, buffer, size), 0);
        memset(garbage, 0x5a, sizeof garbage);
        expect("deserialize_garbage", deserialize(a, garbage, sizeof garbage, &restored), 3);
        buffer[size / 2] ^= 1;
        expect("deserialize_corrupted", deserialize(a, buffer, size, &restored), 3);
        buffer[size / 2] ^= 1;
        expect("deserialize", deserialize(a, buffer, size, &restored), 0);
        expect("setFMUstate_foreign", set_state(a, (void *)garbage), 3);
        expect("setFMUstate", set_state(a, restored), 0);
        expect("doStep_after_restore", do_step(a, 1e-4, 1e-4, 1), 0);
        expect("getReal", get_real(a, vr_out, n_out, y), 0);
        expect("setFMUstate_again", set_state(a, state), 0);
        expect("doStep_again", do_step(a, 1e-4, 1e-4, 1), 0);
        expect("getReal_again", get_real(a, vr_out, n_out, y2), 0);
        printf("rollback_identical %d\n", memcmp(y, y2, n_out * sizeof(double)) == 0);
        if (memcmp(y, y2, n_out * sizeof(double)) != 0) failures++;
        expect("freeFMUstate", free_state(a, &state), 0);
        expect("freeFMUstate_null", free_state(a, &state), 0);
        free(buffer);
        if (instantiate("b", 1, "{not-the-guid}", "", &callbacks, 0, 1) != NULL) {
            printf("wrong_guid_instantiated UNEXPECTED\n");
            failures++;
        }
        b = start("b", argv[2]);
        expect("b_setReal", set_real(b, &vr_in, 1, &force), 0);
        expect("b_doStep", do_step(b, 0.0, 1e-4, 1), 0);
        expect("a_reset", reset(a), 0);
        expect("a_doStep_after_reset", do_step(a, 0.0, 1e-4, 1), 3);
        expect("b_terminate", terminate(b), 0);
        expect("b_doStep_terminated", do_step(b, 1e-4, 1e-4, 1), 3);
        free_instance(a); /* with two FMU states it still owns: freed with it */
        free_instance(b);
        free_instance(NULL);
        dlclose(lib);
        printf("failures %d\n", failures);
        return failures ? 1 : 0;
    }
    fprintf(stderr, "unknown mode %s\n", argv[5]);
    return 2;
}
