/*
 * config.h: constants of the manipulator FMU (one model core, any robot).
 */
#ifndef MANIP_FMU_CONFIG_H
#define MANIP_FMU_CONFIG_H

/* The robot description the FMU reads at instantiation (written by `manip build`). */
#define FMU_ROBOT_FILE "robot.txt"
#define FMU_ROBOT_MAGIC "manip-robot 1"

/* Relative tolerance when the importer gives none (fmi2SetupExperiment / fmi3EnterInitializationMode). */
#define FMU_DEFAULT_TOLERANCE 1e-6
/* Absolute tolerance = relative tolerance * this (per state component). */
#define FMU_ATOL_SCALE 1.0
/* Stick-slip and stop events allowed within one communication step before the step is refused. */
#define FMU_MAX_EVENTS_PER_STEP 10000
/* CVODE internal steps allowed within one communication step. */
#define FMU_MAX_INTERNAL_STEPS 100000

/* Solver statistics (manip_fmu_statistics), summed over CVODE re-initializations. */
enum {
    FMU_STAT_STEPS,        /* CVODE internal steps */
    FMU_STAT_RHS,          /* right-hand-side calls by the integrator */
    FMU_STAT_ROOTS,        /* root-function (stick-slip indicator) calls */
    FMU_STAT_EVENTS,       /* friction events (stick and slip transitions) */
    FMU_STAT_ERR_FAILS,    /* local error test failures */
    FMU_STAT_NEWTON_ITERS, /* nonlinear iterations (Newton or fixed-point) */
    FMU_STAT_LU_SETUPS,    /* linear solver setups (LU factorizations) */
    FMU_STAT_JAC_EVALS,    /* Jacobian evaluations */
    FMU_STAT_RHS_JAC,      /* right-hand-side calls for difference-quotient Jacobians */
    FMU_STAT_REINITS,      /* CVODE re-initializations (events, state restores) */
    FMU_STAT_ROOTS_REUSED, /* root-function calls at a step's end that reused the last right-hand side */
    FMU_STAT_INPUT_JUMPS,  /* communication points where held inputs jumped: Nordsieck z1 recomputed */
    FMU_STAT_LIMIT_EVENTS, /* impacts on the joint stops and departures from them */
    FMU_STAT_MODES_KEPT,   /* communication points whose stick-slip check the last right-hand side decided */
    FMU_STAT_ABA_RESPONSES, /* input jumps whose response M_FF^-1 dtau the last ABA call gave (no M factored) */
    FMU_STAT_CONV_FAILS,   /* nonlinear iterations that did not converge (CVODE retried the step smaller) */
    FMU_STAT_SOLVER_SWITCHES, /* Adams' changes between fixed-point iteration and Newton (the arm's stiffness) */
    FMU_NSTATS
};

#define FMU_FRICTION_NONE 0
#define FMU_FRICTION_SMOOTH 1
#define FMU_FRICTION_STICK_SLIP 2
#define FMU_INTEGRATOR_BDF 0
#define FMU_INTEGRATOR_ADAMS 1

/* What an FMU is: the arm, or a controller of it (robot.txt's "controller <law>" line; controller.c). */
#define FMU_ARM 0
#define FMU_CONTROL_GRAVITY 1 /* tau = G(q) */
#define FMU_CONTROL_PD 2      /* tau = G(q) + Kp (q_ref - q) + Kd (qd_ref - qd) */
#define FMU_CONTROL_CT 3      /* tau = M(q) (qdd_ref + Kp e + Kd e') + V(q, qd) + G(q), computed torque */

#endif
