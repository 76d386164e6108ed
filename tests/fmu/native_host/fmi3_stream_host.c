/* A minimal FMI 3.0 co-simulation master for native (Python-free) FMUs, used by the
 * tests and the benchmark; the FMI 3 twin of fmi2_stream_host.c (same modes and output).
 *
 * usage: fmi3_stream_host <binary.so> <token> <vr_in> <vr_out1,vr_out2,...> run
 *        fmi3_stream_host <binary.so> <token> <vr_in[,vr_in2]> <vr_outs> bench <steps> <h>
 *        fmi3_stream_host <binary.so> <token> <vr_in> <vr_outs> abuse <vr_param> <value> */
#define _POSIX_C_SOURCE 199309L
#include <dlfcn.h>
#include <math.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

typedef void *fmi3Instance;
typedef uint32_t vr_t;
typedef int fmi3Status;
typedef void (*log_t)(void *, fmi3Status, const char *, const char *);

static void logger(void *env, fmi3Status status, const char *category, const char *message) {
    (void)env;
    fprintf(stderr, "[%d %s] %s\n", status, category, message);
}

static void *lib;
static void *sym(const char *name) {
    void *f = dlsym(lib, name);
    if (!f) { fprintf(stderr, "missing %s\n", name); exit(3); }
    return f;
}

static fmi3Instance (*instantiate)(const char *, const char *, const char *, bool, bool, bool, bool, const vr_t *,
                                   size_t, void *, log_t, void *);
static fmi3Status (*enter)(fmi3Instance, bool, double, double, bool, double);
static fmi3Status (*exit_)(fmi3Instance);
static fmi3Status (*set_real)(fmi3Instance, const vr_t *, size_t, const double *, size_t);
static fmi3Status (*get_real)(fmi3Instance, const vr_t *, size_t, double *, size_t);
static fmi3Status (*do_step)(fmi3Instance, double, double, bool, bool *, bool *, bool *, double *);
static fmi3Status (*terminate)(fmi3Instance);
static fmi3Status (*reset)(fmi3Instance);
static void (*free_instance)(fmi3Instance);
static fmi3Status (*get_state)(fmi3Instance, void **);
static fmi3Status (*set_state)(fmi3Instance, void *);
static fmi3Status (*free_state)(fmi3Instance, void **);
static fmi3Status (*state_size)(fmi3Instance, void *, size_t *);
static fmi3Status (*serialize)(fmi3Instance, void *, uint8_t *, size_t);
static fmi3Status (*deserialize)(fmi3Instance, const uint8_t *, size_t, void **);

static int failures = 0;

static void expect(const char *what, fmi3Status got, fmi3Status want) {
    printf("%s %d%s\n", what, got, got == want ? "" : " UNEXPECTED");
    if (got != want) failures++;
}

static fmi3Status step(fmi3Instance c, double t, double h) {
    bool event, stop, early;
    double last;
    return do_step(c, t, h, true, &event, &stop, &early, &last);
}

static fmi3Instance make(const char *name, const char *token, bool logging) {
    return instantiate(name, token, "/nonexistent", false, logging, false, false, NULL, 0, NULL, logger, NULL);
}

static fmi3Instance start(const char *name, const char *token) {
    fmi3Instance c = make(name, token, false);
    if (!c) { fprintf(stderr, "fmi3InstantiateCoSimulation failed\n"); exit(4); }
    if (enter(c, false, 0.0, 0.0, false, 0.0) || exit_(c)) { fprintf(stderr, "initialisation failed\n"); exit(5); }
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
    vr_t vr_in, vr_ins[16], vr_out[16];
    size_t n_out = 0, n_in = 0, j;
    char *tok;
    if (argc < 6) { fprintf(stderr, "wrong arguments\n"); return 2; }
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "dlopen: %s\n", dlerror()); return 3; }
    instantiate = sym("fmi3InstantiateCoSimulation");
    enter = sym("fmi3EnterInitializationMode"); exit_ = sym("fmi3ExitInitializationMode");
    set_real = sym("fmi3SetFloat64"); get_real = sym("fmi3GetFloat64"); do_step = sym("fmi3DoStep");
    terminate = sym("fmi3Terminate"); reset = sym("fmi3Reset"); free_instance = sym("fmi3FreeInstance");
    get_state = sym("fmi3GetFMUState"); set_state = sym("fmi3SetFMUState"); free_state = sym("fmi3FreeFMUState");
    state_size = sym("fmi3SerializedFMUStateSize"); serialize = sym("fmi3SerializeFMUState");
    deserialize = sym("fmi3DeserializeFMUState");
    for (tok = strtok(argv[3], ","); tok && n_in < 16; tok = strtok(NULL, ",")) vr_ins[n_in++] = atoi(tok);
    if (n_in == 0) { fprintf(stderr, "no input value reference\n"); return 2; }
    vr_in = vr_ins[0];
    for (tok = strtok(argv[4], ","); tok && n_out < 16; tok = strtok(NULL, ",")) vr_out[n_out++] = (vr_t)atoi(tok);

    if (strcmp(argv[5], "run") == 0) {
        fmi3Instance c = start("run", argv[2]);
        double h, u, t = 0.0, y[16];
        while (scanf("%lf %lf", &h, &u) == 2) {
            fmi3Status s;
            size_t k;
            set_real(c, &vr_in, 1, &u, 1);
            s = step(c, t, h);
            if (s != 0) { printf("discard %d\n", s); continue; }
            t += h;
            if (get_real(c, vr_out, n_out, y, n_out)) { fprintf(stderr, "getFloat64 failed\n"); return 6; }
            for (k = 0; k < n_out; k++) printf(k ? " %.17g" : "%.17g", y[k]);
            printf("\n");
        }
        terminate(c);
        free_instance(c);
        return 0;
    }
    if (strcmp(argv[5], "bench") == 0 && argc == 8) {
        long steps = atol(argv[6]), k;
        double h = atof(argv[7]), us[16], y[16], times[5], sink = 0.0;
        int rep;
        fmi3Instance c = start("bench", argv[2]);
        for (rep = 0; rep < 5; rep++) {
            double t0 = now(), t = 0.0;
            for (k = 0; k < steps; k++) {
                double u = 1e5 * sin(0.01 * (double)k);
                for (j = 0; j < n_in; j++) us[j] = u;
                set_real(c, vr_ins, n_in, us, n_in);
                step(c, t, h);
                get_real(c, vr_out, n_out, y, n_out);
                sink += y[0];
                t += h;
            }
            times[rep] = (now() - t0) / (double)steps;
            reset(c);
            enter(c, false, 0.0, 0.0, false, 0.0);
            exit_(c);
        }
        qsort(times, 5, sizeof times[0], compare);
        printf("ns_per_step %.1f\nchecksum %g\n", 1e9 * times[2], sink);
        terminate(c);
        free_instance(c);
        return 0;
    }
    if (strcmp(argv[5], "abuse") == 0 && argc == 8) {
        vr_t vr_param = (vr_t)atoi(argv[6]), bad = 100000;
        double value = atof(argv[7]), other = value * 2.0 + 1.0, nan_ = NAN, big = 1e9, force = 1e5, y[16], y2[16];
        uint8_t garbage[64], *buffer;
        void *state = NULL, *leaked = NULL, *restored = NULL;
        size_t size = 0;
        fmi3Instance a, b;
        a = make("a", argv[2], true);
        if (!a) { fprintf(stderr, "instantiate a failed\n"); return 4; }
        expect("doStep_before_init", step(a, 0.0, 1e-4), 3);
        expect("getFloat64_instantiated", get_real(a, vr_out, 1, y, 1), 3);
        expect("setFloat64_unknown_vr", set_real(a, &bad, 1, &force, 1), 3);
        expect("setFloat64_unknown_vr_again", set_real(a, &bad, 1, &force, 1), 3);
        expect("setFloat64_count_mismatch", set_real(a, &vr_in, 1, &force, 2), 3);
        expect("set_fixed_param_other", set_real(a, &vr_param, 1, &other, 1), 3);
        expect("set_fixed_param_same", set_real(a, &vr_param, 1, &value, 1), 0);
        expect("exitInit_before_enter", exit_(a), 3);
        expect("enterInit", enter(a, false, 0.0, 0.0, false, 0.0), 0);
        expect("enterInit_twice", enter(a, false, 0.0, 0.0, false, 0.0), 3);
        expect("exitInit", exit_(a), 0);
        expect("setFloat64_force", set_real(a, &vr_in, 1, &force, 1), 0);
        expect("doStep", step(a, 0.0, 1e-4), 0);
        expect("getFMUState", get_state(a, &state), 0);
        expect("getFMUState_leaked", get_state(a, &leaked), 0);
        expect("setFloat64_nan", set_real(a, &vr_in, 1, &nan_, 1), 0);
        expect("doStep_nan", step(a, 1e-4, 1e-4), 2);
        expect("setFloat64_beyond_bound", set_real(a, &vr_in, 1, &big, 1), 0);
        expect("doStep_beyond_bound", step(a, 1e-4, 1e-4), 2);
        expect("doStep_negative_step", step(a, 1e-4, -1e-4), 2);
        expect("setFloat64_force_again", set_real(a, &vr_in, 1, &force, 1), 0);
        expect("stateSize", state_size(a, state, &size), 0);
        buffer = (uint8_t *)malloc(size);
        expect("serialize", serialize(a, state, buffer, size), 0);
        memset(garbage, 0x5a, sizeof garbage);
        expect("deserialize_garbage", deserialize(a, garbage, sizeof garbage, &restored), 3);
        buffer[size - 1] ^= 1;
        expect("deserialize_corrupted", deserialize(a, buffer, size, &restored), 3);
        buffer[size - 1] ^= 1;
        expect("deserialize", deserialize(a, buffer, size, &restored), 0);
        expect("setFMUState_foreign", set_state(a, (void *)garbage), 3);
        expect("setFMUState", set_state(a, restored), 0);
        expect("doStep_after_restore", step(a, 1e-4, 1e-4), 0);
        expect("getFloat64", get_real(a, vr_out, n_out, y, n_out), 0);
        expect("setFMUState_again", set_state(a, state), 0);
        expect("doStep_again", step(a, 1e-4, 1e-4), 0);
        expect("getFloat64_again", get_real(a, vr_out, n_out, y2, n_out), 0);
        printf("rollback_identical %d\n", memcmp(y, y2, n_out * sizeof(double)) == 0);
        if (memcmp(y, y2, n_out * sizeof(double)) != 0) failures++;
        expect("freeFMUState", free_state(a, &state), 0);
        expect("freeFMUState_null", free_state(a, &state), 0);
        free(buffer);
        if (make("b", "{not-the-token}", true) != NULL) {
            printf("wrong_token_instantiated UNEXPECTED\n");
            failures++;
        }
        b = start("b", argv[2]);
        expect("b_setFloat64", set_real(b, &vr_in, 1, &force, 1), 0);
        expect("b_doStep", step(b, 0.0, 1e-4), 0);
        expect("a_reset", reset(a), 0);
        expect("a_doStep_after_reset", step(a, 0.0, 1e-4), 3);
        expect("b_terminate", terminate(b), 0);
        expect("b_doStep_terminated", step(b, 1e-4, 1e-4), 3);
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
