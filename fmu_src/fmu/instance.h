/*
 * instance.h: one FMU instance, independent of the FMI version.
 *
 * fmi2Functions.c and fmi3Functions.c are thin layers over these functions.
 * The instance owns the dynamics model (core/manip.h), the variable table,
 * and the CVODE integrator. There is no global state.
 */
#ifndef MANIP_FMU_INSTANCE_H
#define MANIP_FMU_INSTANCE_H

#include <stddef.h>

#include "config.h"
#include "manip.h"

/* Status codes, numerically equal in FMI 2 and FMI 3. */
typedef enum { FMU_OK = 0, FMU_WARNING = 1, FMU_DISCARD = 2, FMU_ERROR = 3, FMU_FATAL = 4 } fmu_status;

/* The Co-Simulation states of FMI 2 (section 4.2.4) and FMI 3 (section 4.2.1). STEP_DISCARDED follows a
 * doStep that returned Discard (FMI 2's stepFailed); ERROR follows any call that returned Error. */
typedef enum { ST_INSTANTIATED, ST_INITIALIZATION, ST_STEP, ST_STEP_DISCARDED, ST_TERMINATED, ST_ERROR,
               ST_EVENT, ST_CONTINUOUS /* Model Exchange: Event Mode, Continuous-Time Mode */ } fmu_state;

/* The FMI calls, grouped by the states the standard's state tables allow them in (call_sequence.c). */
typedef enum {
    CALL_ANY,               /* SetDebugLogging, Reset, FreeFMUState, (De)SerializeFMUState, SetFMUState */
    CALL_SETUP_EXPERIMENT,  /* fmi2SetupExperiment */
    CALL_ENTER_INIT,
    CALL_EXIT_INIT,
    CALL_TERMINATE,
    CALL_GET,               /* fmi2GetReal ..., fmi3GetFloat64 ... */
    CALL_SET,
    CALL_GET_STATE,         /* GetFMUState */
    CALL_DO_STEP,
    CALL_INPUT_DERIVATIVES, /* fmi2SetRealInputDerivatives, fmi3SetInputDerivatives */
    CALL_STATUS,            /* fmi2GetStatus and its typed variants */
    CALL_DERIVATIVES,       /* GetDirectionalDerivative, fmi3GetAdjointDerivative */
    CALL_ME_SET_TIME,       /* Model Exchange: SetTime */
    CALL_ME_SET_STATES,     /* SetContinuousStates */
    CALL_ME_GET,            /* GetDerivatives, GetEventIndicators, GetContinuousStates, GetNominals... */
    CALL_ME_ENTER_EVENT,    /* EnterEventMode */
    CALL_ME_UPDATE,         /* fmi2NewDiscreteStates, fmi3UpdateDiscreteStates */
    CALL_ME_ENTER_CONTINUOUS, /* EnterContinuousTimeMode */
    CALL_ME_COMPLETED,      /* CompletedIntegratorStep */
    CALL_NOT_PROVIDED       /* functions this FMU does not provide: always refused */
} fmu_call;

typedef enum { VT_REAL, VT_INT, VT_BOOL, VT_ENUM } var_type;
typedef enum { CA_PARAMETER, CA_INPUT, CA_OUTPUT, CA_INDEPENDENT, CA_LOCAL } var_causality;
typedef enum { VA_FIXED, VA_CONTINUOUS, VA_DISCRETE, VA_CONSTANT } var_variability;
/* Output groups, computed on demand after a step. */
typedef enum { G_NONE = 0, G_STATE, G_DYNAMICS, G_POSE, G_ENERGY, G_EVENTS } var_group;

typedef struct {
    char name[48];
    const char *unit;        /* NULL: dimensionless */
    const char *description;
    const char *declared;    /* enumeration type name, or NULL */
    var_type type;
    var_causality causality;
    var_variability variability;
    var_group group;
    double *real;            /* storage: exactly one of real / integer is set */
    int *integer;
    double min, max;         /* bounds checked on set (NaN always refused) */
    int infinite_ok;         /* +-inf accepted (a stop or effort limit that is not there); else refused */
} fmu_var;

typedef void (*fmu_logger)(void *env, int status, const char *category, const char *message);

/* Log categories (bit flags). */
enum { LOG_EVENTS = 1, LOG_STATUS_WARNING = 2, LOG_STATUS_DISCARD = 4, LOG_STATUS_ERROR = 8, LOG_SOLVER = 16,
       LOG_CALLS = 32, LOG_ALL = 63 };

struct fmu_integrator; /* integrator.c */

/* A controller FMU's variables (controller.c): from the same robot model as the arm's. */
typedef struct {
    double *q, *qd, *q_ref, *qd_ref, *qdd_ref; /* inputs (n each): measured state, reference */
    double *tau;                               /* output (n) */
    double *kp, *kd, *tau_max;                 /* gains; |tau| clipped to tau_max (0 or +inf: none) */
    int ref_internal;                          /* the reference from q_ref(t) = ref_q0 + ref_amplitude (1 - cos 2 pi f t) */
    double *ref_q0, *ref_amplitude, ref_frequency;
    double *a, *ref;                           /* scratch: the commanded acceleration (n), the reference (3 n) */
} fmu_controller;

typedef struct fmu_instance {
    char *name;
    unsigned token_hash; /* FNV-1a of the GUID / instantiation token: a serialized state names its FMU */
    fmu_logger log;
    void *log_env;
    unsigned log_mask;   /* enabled categories; 0 when logging is off */
    fmu_state state;
    int fmi_version;     /* 2 or 3: the state tables differ in a few places */
    int model_exchange;  /* instantiated for Model Exchange (model_exchange.c): the importer integrates */

    manip_model *model;  /* parameters live in model->joint / model->link */
    int n;

    /* variables */
    double time;
    double *q0, *qd0;
    double *tau, f_ext[3], n_ext[3];                   /* inputs */
    double *dtau, df_ext[3], dn_ext[3];                /* their first derivatives for the next step (FMI 2) */
    double *q, *qd, *qdd, *tau_f;                      /* outputs */
    int *stuck;
    int *at_limit;                                     /* -1 on the lower stop, +1 on the upper, 0 free */
    double *tau_limit;                                 /* the stop's reaction */
    int limit_events;                                  /* impacts, and departures from a stop */
    double *z;                                         /* the 2 n event indicators (Model Exchange) */
    double p_tool[3], quat_tool[4], kinetic_energy, potential_energy;
    int friction_events;
    int friction_model, integrator_kind;               /* in effect: see fmu_apply_codes */
    int friction_model_enum, integrator_enum;          /* the Enumeration parameters */
    int friction_model_code, integrator_code;          /* their Integer twins: -1, or the item's value */
    double max_step;
    double tolerance;
    int pending_tolerance_defined;   /* fmi2SetupExperiment, applied at EnterInitializationMode */
    double pending_tolerance, pending_start;
    double last_successful_time;
    unsigned outputs_valid; /* bit per var_group */

    fmu_var *vars;
    int nvars;
    int nparams;         /* variables of causality parameter: part of a saved state */
    double *start;       /* every variable's value at instantiation, for reset */

    /* stick-slip mode */
    double *dir;
    int *starting;       /* sliding joints released from rest, not yet under way (integrator.c) */

    struct fmu_integrator *cv;
    double *scratch;     /* 10 n + 16 doubles (integrator.c) */

    int controller;      /* FMU_ARM, or the FMU is a controller with this law (FMU_CONTROL_*) */
    fmu_controller *ctrl;
} fmu_instance;

/* Read resources/robot.txt, build the model and the variable table. */
fmu_instance *fmu_instantiate(const char *name, const char *token, const char *resource_dir, fmu_logger log, void *env,
                              int logging_on);
void fmu_free(fmu_instance *fi);
void fmu_set_logging(fmu_instance *fi, int on, size_t ncat, const char *const cats[]);

fmu_status fmu_enter_initialization(fmu_instance *fi, int tolerance_defined, double tolerance, double start_time);
fmu_status fmu_exit_initialization(fmu_instance *fi);
fmu_status fmu_do_step(fmu_instance *fi, double t, double h, double *last_time);
fmu_status fmu_terminate(fmu_instance *fi);
fmu_status fmu_reset(fmu_instance *fi);

fmu_status fmu_get_real(fmu_instance *fi, const unsigned *vr, size_t nvr, double *v);
fmu_status fmu_set_real(fmu_instance *fi, const unsigned *vr, size_t nvr, const double *v);
/* fmi2SetRealInputDerivatives: first derivatives of inputs, extrapolated over the next step. */
void fmu_clear_input_derivatives(fmu_instance *fi);
fmu_status fmu_set_input_derivatives(fmu_instance *fi, const unsigned *vr, size_t nvr, const int *order,
                                     const double *v);
fmu_status fmu_get_int(fmu_instance *fi, const unsigned *vr, size_t nvr, long long *v, var_type want);
fmu_status fmu_set_int(fmu_instance *fi, const unsigned *vr, size_t nvr, const long long *v, var_type want);

/* Saved state: everything needed to continue bitwise. */
typedef struct fmu_saved fmu_saved;
fmu_status fmu_get_state(fmu_instance *fi, fmu_saved **s);
fmu_status fmu_set_state(fmu_instance *fi, const fmu_saved *s);
void fmu_free_state(fmu_saved *s);
size_t fmu_state_size(const fmu_instance *fi); /* of a serialized state */
fmu_status fmu_serialize(fmu_instance *fi, const fmu_saved *s, unsigned char *buf, size_t size);
fmu_status fmu_deserialize(fmu_instance *fi, const unsigned char *buf, size_t size, fmu_saved **s);

/* Logging helpers (category checked against the mask). */
void fmu_log(fmu_instance *fi, int status, unsigned category, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;
const char *fmu_state_name(fmu_state s);

/* call_sequence.c: the state machine. fmu_allowed is 0 (logged, and the instance is in ERROR) when the
 * standard does not allow the call in the current state; fmu_done puts the instance in ERROR when a call
 * returns Error: from then on only what the standard permits after an error succeeds. */
int fmu_allowed(fmu_instance *fi, fmu_call call, const char *fn);
fmu_status fmu_done(fmu_instance *fi, fmu_status st);
/* Arrays must be given for nvr > 0: log and return 0 if one is NULL. */
int fmu_arrays_given(fmu_instance *fi, const char *fn, size_t nvr, const void *a, const void *b);

/* variables.c */
int fmu_build_variables(fmu_instance *fi);
fmu_var *fmu_lookup(fmu_instance *fi, unsigned vr);
int fmu_find_by_name(const fmu_instance *fi, const char *name);

/* outputs.c */
int fmu_update_outputs(fmu_instance *fi, unsigned groups);

/* controller.c */
int fmu_controller_create(fmu_instance *fi);
void fmu_controller_free(fmu_instance *fi);
int fmu_controller_variables(fmu_instance *fi);
/* tau from the inputs (or the internal reference) at fi->time; 0, or -1 with the model's message. */
int fmu_controller_torque(fmu_instance *fi);
const char *fmu_controller_name(int law);

/* dynamics.c: the state derivative and its Jacobian, in the current mode */
int fmu_has_wrench(const fmu_instance *fi);
/* The inputs at fi->time + dt (extrapolated with their derivatives; tau clipped to the effort limits): tau (n),
 * w (6) = [f_ext; n_ext]. */
void fmu_input_values(const fmu_instance *fi, double dt, double *tau, double *w);
/* out += J(q)^T w, the joint torques of the tool wrench w = [f; n] (base coordinates). */
int fmu_add_wrench_torque(fmu_instance *fi, const double *q, const double *w, double *out);
/* tau + J(q)^T [f_ext; n_ext] at time t into out (n). */
int fmu_applied_torque(fmu_instance *fi, double t, const double *q, double *out);
/* The joints stuck by friction or on a stop. */
int fmu_count_locked(const fmu_instance *fi);
int fmu_state_jacobian(fmu_instance *fi, double t, const double *x, double *dq, double *dqd, double *qdd, double *du);
/* Actuator j's torque input is at or beyond its effort limit (clipped: d tau_applied / d tau_j = 0). */
int fmu_effort_clipped(const fmu_instance *fi, int j);

/* events.c: the modes' event indicators and events */
double fmu_start_velocity(const fmu_instance *fi);
int fmu_event_indicators(fmu_instance *fi, double t, const double *x, const double *tau_f_known, double *friction,
                         double *stop);
int fmu_handle_events(fmu_instance *fi, double t, const int *friction_found, const int *stop_found);
/* A consistent mode where the inputs changed (stuck joints that now slip, stops left); *changed: any mode did. */
int fmu_check_modes(fmu_instance *fi, int *changed);
void fmu_update_starting(fmu_instance *fi);

/* model_exchange.c: the importer integrates x = (q, qd), 2 n states, with 2 n event indicators */
#define FMU_ME_STATES(fi) (2 * (size_t)(fi)->n)
#define FMU_ME_INDICATORS(fi) (2 * (size_t)(fi)->n)
fmu_status fmu_me_set_time(fmu_instance *fi, double t);
fmu_status fmu_me_set_states(fmu_instance *fi, const double *x, size_t nx);
fmu_status fmu_me_get_states(fmu_instance *fi, double *x, size_t nx);
fmu_status fmu_me_get_nominals(fmu_instance *fi, double *x, size_t nx);
fmu_status fmu_me_get_derivatives(fmu_instance *fi, double *dx, size_t nx);
fmu_status fmu_me_get_event_indicators(fmu_instance *fi, double *z, size_t nz);
fmu_status fmu_me_enter_event_mode(fmu_instance *fi);
/* The event iteration's one pass: the modes updated; *states_changed when q or qd jumped. */
fmu_status fmu_me_update_discrete_states(fmu_instance *fi, int *states_changed);
fmu_status fmu_me_enter_continuous_mode(fmu_instance *fi);
fmu_status fmu_me_completed_step(fmu_instance *fi, int *enter_event_mode);
int fmu_me_update_indicators(fmu_instance *fi); /* fi->z from the current state (the event indicator variables) */

/* derivatives.c: directional derivatives of the unknowns (state derivatives, outputs) with respect to the
 * knowns (states in Model Exchange, inputs) at the current point; adjoint: seed over the unknowns. */
fmu_status fmu_directional_derivative(fmu_instance *fi, const unsigned *unknowns, size_t nu, const unsigned *knowns,
                                      size_t nk, const double *seed, double *sensitivity, int adjoint);

/* integrator.c */
int fmu_integrator_create(fmu_instance *fi);
void fmu_integrator_free(fmu_instance *fi);
int fmu_integrator_restart(fmu_instance *fi);
fmu_status fmu_integrate(fmu_instance *fi, double t_end, double *last_time);
/* qdd and tau_f at the current state and inputs, in the current friction mode. */
/* q'' and the friction torques at time t of the current step (inputs extrapolated to t). */
int fmu_accelerations(fmu_instance *fi, double t, const double *q, const double *qd, double *qdd, double *tau_f,
                      double *tau_limit);
/* The friction model and the integrator in effect: an Integer twin (friction_model_code, integrator_code)
 * that is not -1 wins over its Enumeration. Importers without Enumerations (libcosim) set the twins. */
void fmu_apply_codes(fmu_instance *fi);
/* q0 inside [lower, upper]: 0, or -1 with the variable named in the log. */
int fmu_check_start_in_range(fmu_instance *fi);
int fmu_initial_modes(fmu_instance *fi);
/* CVODE steps, RHS calls and root-function calls since initialization. */
void fmu_integrator_stats(const fmu_instance *fi, long out[FMU_NSTATS]);

#endif
