/* trackcore native FMU core: the exact zero-order-hold stepping of a passive linear
 * track model in real block-diagonal modal form, shared by the FMI 2.0 and FMI 3.0
 * co-simulation wrappers (trackcore_fmi2.c, trackcore_fmi3.c).
 *
 * Model (generated per export in trackcore_model.c, constant data only):
 *   x' = A x + B u,  y = C x,  A = V diag(lambda) V^-1 (diagonalisable, stable).
 * In modal coordinates z = V^-1 x every complex-conjugate pair lambda = sigma +- i omega
 * (omega > 0) is kept as one real 2x2 block on (a, b) = (Re z, Im z) of the member with
 * omega > 0, every real eigenvalue as a 1x1 block.  Over a step h with u held:
 *   z <- e^{lambda h} z + (e^{lambda h} - 1) / lambda * (V^-1 B) u
 *   y  = sum over pairs of 2 Re(c z) + sum over real modes of c z,  c = (C V) column
 * Phi = e^{lambda h} and Gamma = (e^{lambda h} - 1)/lambda (V^-1 B) are recomputed with
 * exp, expm1, cos and sin whenever h changes.
 *
 * A wheel-on-track model (tc_model.wheel not NULL) steps instead a wheel mass on a
 * Hertz contact on the track's complex modal coordinates, with a first-order hold of
 * the contact force over each internal sub-step and Newton on the contact compression
 * (the interaction library's InteractionStepper: a wheel or a rigid wheelset, no
 * suspension); its inputs are the vehicle force [N] and an extra irregularity [m] per
 * contact, its built-in
 * irregularity a table in distance, linearly interpolated (see tc_wheel).
 *
 * Portable C99; no global mutable state: everything lives in a tc_instance. */
#ifndef TRACKCORE_CORE_H
#define TRACKCORE_CORE_H

#include <stddef.h>
#include <stdint.h>

#if defined(__GNUC__) && !defined(_WIN32) && !defined(__CYGWIN__)
#define TC_INTERNAL __attribute__((visibility("hidden")))
#else
#define TC_INTERNAL
#endif

/* Status codes: the numbers of fmi2Status and fmi3Status (OK .. Fatal). */
enum { TC_OK = 0, TC_WARNING = 1, TC_DISCARD = 2, TC_ERROR = 3, TC_FATAL = 4 };

/* Variable types and kinds. */
enum { TC_REAL = 0, TC_INTEGER = 1, TC_BOOLEAN = 2, TC_STRING = 3 };
enum { TC_INPUT = 0, TC_OUTPUT = 1, TC_PARAMETER = 2, TC_CALCULATED = 3, TC_TIME = 4 };

/* Phases of the co-simulation state machine, and masks of them. */
enum { TC_INSTANTIATED = 0, TC_INITIALIZATION = 1, TC_STEPPING = 2, TC_TERMINATED = 3 };
#define TC_IN(phase) (1u << (phase))
#define TC_ANY_PHASE (TC_IN(TC_INSTANTIATED) | TC_IN(TC_INITIALIZATION) | TC_IN(TC_STEPPING) | TC_IN(TC_TERMINATED))

/* Log categories (bit masks); messages with status >= warning are always delivered. */
enum { TC_LOG_ERROR = 1, TC_LOG_DISCARD = 2, TC_LOG_WARNING = 4, TC_LOG_INFO = 8 };

/* One FMU variable; its value reference is its index in tc_model.variables. */
typedef struct {
    const char *name;
    int type;                 /* TC_REAL, TC_INTEGER, TC_BOOLEAN, TC_STRING */
    int kind;                 /* TC_INPUT, TC_OUTPUT, TC_PARAMETER, TC_CALCULATED, TC_TIME */
    int index;                /* input / output number (TC_INPUT / TC_OUTPUT), else -1 */
    double real_value;        /* Real parameter: its fixed value; input: its start value */
    long int_value;           /* Integer / Boolean parameter or calculated parameter value */
    const char *string_value; /* String parameter: its fixed value */
} tc_variable;

/* A wheel-on-track model with n_contacts = 1 (a wheel) or 2 (a rigid wheelset, left
 * and right): the track's modal coordinates z (one per conjugate pair, and the real
 * modes) with z' = lambda z + bm F, rail displacements Re(cd z) and velocities Re(cv z)
 * at the contacts (cd, cv doubled for pairs), the wheel mass (one contact) or the
 * inverse mass matrix of the wheel displacements (wheelset), the Hertz constant, the
 * static load per wheel, the internal step and the built-in irregularity of contact i,
 * r_i(s) at s = table_start[i] + k table_step[i] (k < n_table[i]), zero outside, s = speed t. */
typedef struct {
    int n_contacts;
    int n_modes;
    const double *lam;                /* n_modes x (Re, Im) [1/s] */
    const double *bm;                 /* n_modes x n_contacts x (Re, Im) */
    const double *cd, *cv;            /* n_contacts x n_modes x (Re, Im) */
    double wheel_mass;                /* [kg] */
    double minv[4];                   /* wheelset: M^-1 (2 x 2, row-major) [1/kg] */
    double hertz_constant;            /* [N/m^1.5] */
    double static_load;               /* per wheel [N] */
    double static_compression;        /* (static_load / hertz_constant)^(2/3) [m] */
    double max_step;                  /* internal step [s] */
    double speed;                     /* [m/s] */
    int n_table[2];
    double table_start[2], table_step[2]; /* [m] */
    const double *table[2];           /* [m] */
    double force_limit;               /* |vehicle_force| bound [N] */
    double irregularity_limit;        /* |irregularity| bound [m] */
    double max_substeps;              /* a step needing more internal steps is refused */
} tc_wheel;

/* State values of a wheel-on-track model after the 2 n_modes modal values: the
 * stepper's time, then per contact (n_contacts values each, in this order) contact
 * force, compression, irregularity, wheel displacement and velocity, the last
 * irregularity input, the contact force's largest and smallest value over the last step. */
enum { TC_W_FORCE, TC_W_DELTA, TC_W_R, TC_W_ZW, TC_W_VW, TC_W_IRR, TC_W_FMAX, TC_W_FMIN, TC_W_PER_CONTACT };
#define TC_W_EXTRA(nc) (1 + TC_W_PER_CONTACT * (nc))
/* Inputs of a wheel-on-track model: vehicle forces, then irregularities, per contact;
 * outputs: each of these per contact (output o of contact i at o n_contacts + i). */
enum { TC_W_OUT_F, TC_W_OUT_FMAX, TC_W_OUT_FMIN, TC_W_OUT_ZW, TC_W_OUT_VW, TC_W_OUT_UR, TC_W_OUT_VR, TC_W_N_OUTPUTS };

/* The exported model (constant data, generated). */
typedef struct {
    const char *model_identifier;
    const char *token;              /* GUID (FMI 2) / instantiation token (FMI 3) */
    uint64_t fingerprint;           /* checked when an FMU state is deserialised */
    int n_states, n_pairs, n_real, n_inputs, n_outputs;
    const double *pair_lambda;      /* n_pairs x 2: sigma [1/s], omega [rad/s] > 0 */
    const double *pair_b;           /* n_pairs x n_inputs x 2: Re, Im of V^-1 B */
    const double *pair_c;           /* n_pairs x n_outputs x 2: 2 Re, -2 Im of C V */
    const double *real_lambda;      /* n_real: lambda [1/s] */
    const double *real_b;           /* n_real x n_inputs */
    const double *real_c;           /* n_real x n_outputs */
    double input_limit;             /* a step refuses inputs with |u| > input_limit */
    const char *input_unit;         /* unit of the inputs, for messages */
    int n_variables;
    const tc_variable *variables;
    const tc_wheel *wheel;          /* NULL: a force-in model; else n_pairs = n_real = 0 and the
                                       state is 2 n_modes + TC_W_EXTRA(n_contacts) values */
} tc_model;

typedef struct tc_instance tc_instance;
typedef struct tc_state tc_state;

/* Logger adapter of the wrapper: delivers one finished message to the host. */
typedef void (*tc_logger)(const tc_instance *inst, int status, const char *category, const char *message);
typedef void (*tc_function)(void); /* any function pointer (cast back by the wrapper) */
typedef void *(*tc_alloc_fn)(size_t n, size_t size);
typedef void (*tc_free_fn)(void *p);

struct tc_state {
    tc_state *next;
    double *data;       /* time, u[n_inputs], y[n_outputs], x[n_states] */
};

struct tc_instance {
    uint32_t magic;
    const tc_model *model;
    char *name;
    tc_logger logger;
    tc_function host_logger;    /* the host's callback (type known to the wrapper) */
    void *host_env;             /* the host's environment pointer */
    int logging_on;             /* debug logging on: every enabled category is delivered */
    int log_when_off;           /* logging off: still deliver warnings, discards, errors */
    unsigned log_categories;
    tc_alloc_fn alloc;
    tc_free_fn dealloc;
    int phase;
    double time;
    double *u, *y, *x;          /* inputs, outputs, modal state */
    double *x_next, *y_next;    /* scratch for a step (committed only if finite) */
    double *coef;               /* Phi and Gamma for step size h */
    double h;                   /* step size of coef; 0: none computed */
    tc_state *states;           /* FMU states allocated by this instance */
    char message[1024];
};

#define TC_MAGIC 0x7472636bu /* 'trck' */

TC_INTERNAL tc_instance *tc_instantiate(const tc_model *model, const char *instance_name, const char *token,
                                        tc_logger logger, tc_function host_logger, void *host_env, int logging_on,
                                        int log_when_off, tc_alloc_fn alloc, tc_free_fn dealloc, const char *function);
TC_INTERNAL void tc_free_instance(tc_instance *inst);
TC_INTERNAL void tc_log(tc_instance *inst, int status, const char *format, ...);
TC_INTERNAL int tc_valid(const void *instance);
TC_INTERNAL int tc_check_phase(tc_instance *inst, unsigned allowed, const char *function);
TC_INTERNAL int tc_set_debug_logging(tc_instance *inst, int logging_on, size_t n, const char *const categories[],
                                     const char *const names[4], const char *function);

TC_INTERNAL int tc_enter_initialization(tc_instance *inst, double start_time, const char *function);
TC_INTERNAL int tc_exit_initialization(tc_instance *inst, const char *function);
TC_INTERNAL int tc_terminate(tc_instance *inst, const char *function);
TC_INTERNAL int tc_reset(tc_instance *inst, const char *function);
TC_INTERNAL int tc_do_step(tc_instance *inst, double t, double h, const char *function);

/* Values: check_set validates one assignment without applying it (apply = 0) or
 * applies a validated one (apply = 1); callers validate every element first so that a
 * refused call changes nothing. */
TC_INTERNAL int tc_check_references(tc_instance *inst, const uint32_t vr[], size_t nvr, const void *values,
                                    int type, const char *function);
TC_INTERNAL int tc_set_value(tc_instance *inst, uint32_t vr, int type, double r, long i, const char *s, int apply,
                             const char *function);
TC_INTERNAL int tc_get_value(tc_instance *inst, uint32_t vr, int type, double *r, long *i, const char **s,
                             const char *function);

/* FMU states. */
TC_INTERNAL int tc_get_state(tc_instance *inst, void **state, const char *function);
TC_INTERNAL int tc_set_state(tc_instance *inst, const void *state, const char *function);
TC_INTERNAL int tc_free_state(tc_instance *inst, void **state, const char *function);
TC_INTERNAL size_t tc_serialized_size(const tc_instance *inst);
TC_INTERNAL int tc_serialized_state_size(tc_instance *inst, const void *state, size_t *size, const char *function);
TC_INTERNAL int tc_serialize_state(tc_instance *inst, const void *state, unsigned char *buffer, size_t size,
                                   const char *function);
TC_INTERNAL int tc_deserialize_state(tc_instance *inst, const unsigned char *buffer, size_t size, void **state,
                                     const char *function);

/* Not supported by this FMU: log an error naming the function and return TC_ERROR. */
TC_INTERNAL int tc_unsupported(void *instance, const char *function, const char *reason);

/* The model of this FMU (trackcore_model.c). */
extern TC_INTERNAL const tc_model tc_model_data;

#endif
