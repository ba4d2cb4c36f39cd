/*
 * integrator.c: the forward dynamics x' = f(x), x = (q, qd), integrated by
 * SUNDIALS CVODE (Adams-Moulton by default, or BDF), with the stick-slip
 * transitions as state events found by CVODE's root finder.
 *
 *   q'  = qd
 *   qd' = qdd(q, qd, tau + J^T w)   (core: ABA, or the stick-slip solve)
 *
 * Inputs are held over a communication step, or extrapolated linearly when the
 * importer gave their derivatives; where they jump at a communication point, CVODE's
 * history takes the new first derivative (absorb_input_jump). CVODE keeps its history across steps and is
 * re-initialized at every friction event, after a saved state is taken or
 * restored, and at initialization. A step that fails is undone: friction events
 * inside it changed the mode, so the mode at the step's start is kept aside.
 *
 * Stop indicator of a sliding joint: g = dir qd, which reaches 0 when the joint
 * stops. A joint released from rest (qd = 0) creeps at first, with |qd| below
 * what the integration resolves (CVODE's Newton iteration converges to about
 * the absolute tolerance): the sign of qd is noise, and a stop indicator on it
 * would stop, release and stop the joint again at the same instant. Until the
 * joint is under way (dir qd > v_start, checked at communication points), its
 * indicator is g = dir qd + v_start, v_start = 10 x the absolute tolerance.
 *
 * Hard stops (core/joint_limits.c) are events and modes too. A free joint with a stop has the indicator
 * g = its distance to the stop (both stops: (upper - q)(q - lower)/(upper - lower)); at g = 0 moving outward
 * it hits: q is set to the bound, and the impact's impulses change qd through M. A joint that rebounds slower
 * than the integration resolves (its next bounce would rise less than 10 absolute tolerances: Zeno) comes
 * to rest on the stop: qdd_i = 0, and its indicator is the reaction -at_limit tau_limit, which leaves the
 * stop where it crosses 0. Modes combine: a joint is free, stuck by friction, or on a stop (no friction
 * there: the stop takes the load).
 */
#include "instance.h"
#include "linalg.h"
#include "sundials_kernels.h"

#include <cvode/cvode.h>
#include <math.h>
#include <nvector/nvector_serial.h>
#include <stdlib.h>
#include <string.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>
#include <sunnonlinsol/sunnonlinsol_fixedpoint.h>
#include <sunnonlinsol/sunnonlinsol_newton.h>

#if SUNDIALS_VERSION_MAJOR >= 7
#define MANIP_COMM_NULL SUN_COMM_NULL
#else
#define MANIP_COMM_NULL NULL
typedef int SUNErrCode;
#endif

struct fmu_integrator {
    SUNContext ctx;
    void *mem;           /* the CVODE integrating */
    void *mem_spare;     /* Adams: its other CVODE (Newton while fixed-point iteration integrates, or the reverse) */
    N_Vector y;
    SUNMatrix A;
    SUNLinearSolver LS;
    int nroots, nfric, nlim; /* roots: nfric stick-slip indicators (n or 0), then nlim stop indicators */
    int *lim_index;      /* the joints with a stop (nlim) */
    int *rootsfound;
    int *mode0;          /* stuck, starting, at_limit at the step's start (3 n), for undoing a failed step */
    double *state0;      /* q, qd, dir at the step's start (3 n) */
    int restart;
    double t;            /* CVODE's current time */
    /* The friction torques of the last right-hand side, at time rhs_t in the current mode and inputs
     * (rhs_valid): the stop indicators at the end of a step reuse them (see roots). */
    double *rhs_tau_f;
    double rhs_t;
    int rhs_valid;
    int limit_events0;   /* fi->limit_events at the step's start */
    long reused;         /* root-function calls served by rhs_tau_f (FMU_STAT_ROOTS_REUSED) */
    double *u_end;       /* the inputs (tau, f_ext, n_ext) at the last step's end, as that step saw them (n + 6) */
    long jumps;          /* communication points where the inputs jumped (FMU_STAT_INPUT_JUMPS) */
    /* torque_response's span: it began at q_resp in mode stuck_resp (resp_valid), has served resp_points
     * communication points, and follows a quick one (resp_quick). Where resp_factored, M_FF(q_resp), the mass
     * matrix of the joints free in that mode, is Cholesky-factored: nfree, their indices, the factor (n x n
     * storage). */
    int resp_valid, resp_factored, resp_points, resp_quick, nfree;
    int *free_index, *stuck_resp;
    double *M, *L_resp, *q_resp;
    double *T_resp;      /* M_LF M_FF^-1 at q_resp: row l of a locked joint, the columns of the free ones (n x n) */
    long modes_kept;     /* communication points whose mode check the last right-hand side decided (FMU_STAT_MODES_KEPT) */
    long aba_responses;  /* torque responses aba_responds gave (FMU_STAT_ABA_RESPONSES) */
    double *jac_work;    /* dqdd/dq, dqdd/dqd (n x n each) and qdd (n) of the analytic Jacobian (jacobian) */
    /* Adams' two nonlinear solvers, each in its own CVODE (choose_solver): fixed-point iteration while the arm is
     * not stiff, Newton on the analytic Jacobian where it is. newton: the active CVODE's is Newton (BDF: always). */
    SUNNonlinearSolver nls_fixed;
    double fp_rate, fp_delp, fp_gamma; /* its contraction rate, last correction and the gamma of the rate */
    int newton, side_checks; /* side_checks: consecutive checks that found the other solver the better */
    long steps_checked, reinits_checked; /* the step and re-initialization counts at the last check */
    double t_checked;        /* and its time */
    long switches;           /* FMU_STAT_SOLVER_SWITCHES */
    double *stiff_work;      /* damping_rate's factor of M_FF and M_FF^-1 D (n x n each) */
    long stats[FMU_NSTATS]; /* counters summed over the runs before the last re-initialization */
};

/* CVODE's counters since its last (re)initialization, in the order of FMU_STAT_*. */
static void cvode_counters(const struct fmu_integrator *cv, long out[FMU_NSTATS])
{
    for (int k = 0; k < FMU_NSTATS; ++k) out[k] = 0;
    CVodeGetNumSteps(cv->mem, &out[FMU_STAT_STEPS]);
    CVodeGetNumRhsEvals(cv->mem, &out[FMU_STAT_RHS]);
    if (cv->nroots) CVodeGetNumGEvals(cv->mem, &out[FMU_STAT_ROOTS]);
    CVodeGetNumErrTestFails(cv->mem, &out[FMU_STAT_ERR_FAILS]);
    CVodeGetNumNonlinSolvIters(cv->mem, &out[FMU_STAT_NEWTON_ITERS]);
    CVodeGetNumNonlinSolvConvFails(cv->mem, &out[FMU_STAT_CONV_FAILS]);
    CVodeGetNumLinSolvSetups(cv->mem, &out[FMU_STAT_LU_SETUPS]);
    if (cv->newton) { /* the fixed-point CVODE has no linear solver */
        CVodeGetNumJacEvals(cv->mem, &out[FMU_STAT_JAC_EVALS]);
        CVodeGetNumLinRhsEvals(cv->mem, &out[FMU_STAT_RHS_JAC]);
    }
}

/* Re-initialize at t, keeping the statistics (CVodeReInit zeroes CVODE's counters). */
static int reinit(fmu_instance *fi, double t)
{
    struct fmu_integrator *cv = fi->cv;
    long v[FMU_NSTATS];
    cvode_counters(cv, v);
    for (int k = 0; k < FMU_NSTATS; ++k) cv->stats[k] += v[k];
    ++cv->stats[FMU_STAT_REINITS];
    cv->rhs_valid = 0;
    int flag = CVodeReInit(cv->mem, t, cv->y);
    if (flag) {
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "CVodeReInit failed (flag %d) at t = %g", flag, t);
        return -1;
    }
    cv->t = t;
    return 0;
}


/* ---- the right-hand side and its Jacobian (dynamics.c) ------------------------- */

/* CVODE's Jacobian of rhs, analytic (fmu_state_jacobian): no right-hand side is evaluated for it. */
static int jacobian(sunrealtype t, N_Vector y, N_Vector fy, SUNMatrix Jm, void *user, N_Vector t1, N_Vector t2,
                    N_Vector t3)
{
    (void)fy; (void)t1; (void)t2; (void)t3;
    fmu_instance *fi = user;
    const int n = fi->n, nx = 2 * n;
    double *dq = fi->cv->jac_work, *dqd = dq + (size_t)n * n, *qdd = dqd + (size_t)n * n;
    if (fmu_state_jacobian(fi, t, N_VGetArrayPointer(y), dq, dqd, qdd, NULL)) return 1; /* recoverable */
    for (int j = 0; j < nx; ++j) {
        double *col = SUNDenseMatrix_Column(Jm, j);
        for (int i = 0; i < n; ++i) {
            col[i] = j == n + i ? 1.0 : 0.0;
            col[n + i] = j < n ? dq[(size_t)i * n + j] : dqd[(size_t)i * n + (j - n)];
        }
    }
    return 0;
}

static int rhs(sunrealtype t, N_Vector y, N_Vector ydot, void *user)
{
    fmu_instance *fi = user;
    const int n = fi->n;
    const double *x = N_VGetArrayPointer(y);
    double *dx = N_VGetArrayPointer(ydot);
    double *tau_f = fi->scratch + 2 * n;
    struct fmu_integrator *cv = fi->cv;
    cv->rhs_valid = 0;
    if (fmu_accelerations(fi, t, x, x + n, dx + n, tau_f, NULL)) return 1; /* recoverable: CVODE retries smaller */
    memcpy(dx, x + n, (size_t)n * sizeof(double));
    if (cv->rhs_tau_f) {
        memcpy(cv->rhs_tau_f, tau_f, (size_t)n * sizeof(double));
        cv->rhs_t = t;
        cv->rhs_valid = 1;
    }
    return 0;
}

/* Margin of a stuck joint's stop indicator beyond which the last right-hand side's friction torque
 * may stand in for the exact one (a fraction of its static limit). */
#define FMU_REUSE_MARGIN 1e-2

/* A stuck joint's friction torque tau_f, known to within unsure, is clear of its static limit by more than
 * FMU_REUSE_MARGIN of it. */
static int clear_of_limit(double limit, double tau_f, double unsure)
{
    return limit - fabs(tau_f) > FMU_REUSE_MARGIN * limit + unsure;
}

/* At the end of a step CVODE asks for the indicators at (t_n, y_n), right after its Newton iteration
 * evaluated the right-hand side at (t_n, y') with |y_n - y'| below the iteration's tolerance. A stuck
 * joint's holding torque changes by far less than 1 % of its static limit between the two (about
 * 1e-4 N m for |dy| ~ 1e-6), so where every stuck joint is farther than that from its limit, the
 * indicators have the signs of the last right-hand side's: reuse its friction torques instead of a
 * locked-ABA pass. CVODE decides on crossings by those signs; the values (off by that 1e-4 at most)
 * only seed the next root search, whose evaluations inside the step are computed. So is everything
 * else: another time, a joint near its limit, a new mode or new inputs (re-initialization). */
static int reuse_rhs_friction(const fmu_instance *fi, double t)
{
    const struct fmu_integrator *cv = fi->cv;
    if (!cv->rhs_valid || cv->rhs_t != t) return 0;
    for (int i = 0; i < fi->n; ++i) {
        if (fi->at_limit[i]) return 0; /* its indicator is the stop's reaction: computed */
        if (!fi->stuck[i]) continue;
        const double limit = fi->model->joint[i].friction.static_;
        if (!clear_of_limit(limit, cv->rhs_tau_f[i], 0.0)) return 0;
    }
    return 1;
}

/* CVODE's root functions: the nfric friction indicators, then the stop indicators of the nlim joints with a stop
 * (events.c), the last right-hand side's friction torques standing in for a solve where they can. */
static int roots(sunrealtype t, N_Vector y, sunrealtype *g, void *user)
{
    fmu_instance *fi = user;
    struct fmu_integrator *cv = fi->cv;
    double stop[MANIP_MAX_DOF];
    const double *known = NULL;
    if (cv->nfric && fmu_count_locked(fi) && reuse_rhs_friction(fi, t)) {
        known = cv->rhs_tau_f;
        ++cv->reused;
    }
    if (fmu_event_indicators(fi, t, N_VGetArrayPointer(y), known, cv->nfric ? g : NULL, cv->nlim ? stop : NULL))
        return -1;
    for (int k = 0; k < cv->nlim; ++k) g[cv->nfric + k] = stop[cv->lim_index[k]];
    return 0;
}


#if SUNDIALS_VERSION_MAJOR >= 7
static void err_handler(int line, const char *func, const char *file, const char *msg, SUNErrCode code,
                        void *user, SUNContext ctx)
{
    (void)line; (void)file; (void)code; (void)ctx;
    fmu_log(user, FMU_WARNING, LOG_SOLVER, "CVODE (%s): %s", func, msg);
}
#else
static void err_handler(int code, const char *module, const char *function, char *msg, void *user)
{
    fmu_log(user, code < 0 ? FMU_WARNING : FMU_OK, LOG_SOLVER, "%s (%s): %s", module, function, msg);
}
#endif

/* CVODE's convergence test of its corrector (cvNlsConvTest), for the fixed-point iteration, with the contraction
 * rate kept across steps. CVODE keeps Newton's rate between its linear-solver setups, but restarts it at 1 every
 * step where no linear solver is attached: every step then takes a second iteration to prove its first converged.
 * The map y -> y_pred + gamma f(y) contracts at a rate proportional to gamma: the rate carries over from step to
 * step (events' re-initializations included) scaled by the ratio of their gammas, and starts over at 1 where the
 * integrator restarts (fmu_integrator_restart). CRDOWN 0.3 and RDIV 2 are CVODE's. */
static int fixed_point_converged(SUNNonlinearSolver nls, N_Vector ycor, N_Vector delta, sunrealtype tol, N_Vector ewt,
                                 void *user)
{
    (void)ycor;
    struct fmu_integrator *cv = ((fmu_instance *)user)->cv;
    const double del = N_VWrmsNorm(delta, ewt);
    int m = 0;
    sunrealtype gamma = 0.0;
    if (SUNNonlinSolGetCurIter(nls, &m) || CVodeGetCurrentGamma(cv->mem, &gamma)) return -1;
    if (m == 0) { /* a new step: the rate scales with gamma */
        cv->fp_rate = cv->fp_gamma != 0.0 ? cv->fp_rate * fabs(gamma / cv->fp_gamma) : 1.0;
        cv->fp_gamma = gamma;
    }
    if (m > 0) cv->fp_rate = fmax(0.3 * cv->fp_rate, del / cv->fp_delp);
    if (del * fmin(1.0, cv->fp_rate) <= tol) return 0; /* converged */
    if (m > 0 && del > 2.0 * cv->fp_delp) return SUN_NLS_CONV_RECVR; /* diverging: CVODE retries smaller */
    cv->fp_delp = del;
    return SUN_NLS_CONTINUE;
}

/* ---- setup ----------------------------------------------------------------- */

void fmu_integrator_free(fmu_instance *fi)
{
    struct fmu_integrator *cv = fi->cv;
    if (!cv) return;
    if (cv->mem) CVodeFree(&cv->mem);
    if (cv->mem_spare) CVodeFree(&cv->mem_spare);
    if (cv->nls_fixed) SUNNonlinSolFree(cv->nls_fixed);
    if (cv->LS) SUNLinSolFree(cv->LS);
    if (cv->A) SUNMatDestroy(cv->A);
    if (cv->y) N_VDestroy(cv->y);
    if (cv->ctx) SUNContext_Free(&cv->ctx);
    free(cv->rootsfound);
    free(cv->lim_index);
    free(cv->mode0);
    free(cv->state0);
    free(cv->rhs_tau_f);
    free(cv->u_end);
    free(cv->free_index);
    free(cv->stuck_resp);
    free(cv->M);
    free(cv->L_resp);
    free(cv->q_resp);
    free(cv->T_resp);
    free(cv->jac_work);
    free(cv->stiff_work);
    free(cv);
    fi->cv = NULL;
}

static int fail(fmu_instance *fi, const char *what, int flag)
{
    fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "CVODE setup failed in %s (flag %d)", what, flag);
    fmu_integrator_free(fi);
    return -1;
}

/* One CVODE for the method lmm, with Newton on the analytic Jacobian (newton) or fixed-point iteration, the root
 * functions and the step limits. Returns the name of the call that failed (its flag in *flag), or NULL. */
static const char *cvode_memory(fmu_instance *fi, int lmm, int newton, void **out, int *flag)
{
    struct fmu_integrator *cv = fi->cv;
    void *mem = *out = CVodeCreate(lmm, cv->ctx);
    *flag = -1;
    if (!mem) return "CVodeCreate";
#if SUNDIALS_VERSION_MAJOR < 7
    CVodeSetErrHandlerFn(mem, err_handler, fi);
#endif
    if ((*flag = CVodeInit(mem, rhs, fi->time, cv->y))) return "CVodeInit";
    if ((*flag = CVodeSetUserData(mem, fi))) return "CVodeSetUserData";
    if ((*flag = CVodeSStolerances(mem, fi->tolerance, fi->tolerance * FMU_ATOL_SCALE))) return "CVodeSStolerances";
    if (newton) {
        if ((*flag = CVodeSetLinearSolver(mem, cv->LS, cv->A))) return "CVodeSetLinearSolver";
        if ((*flag = CVodeSetJacFn(mem, jacobian))) return "CVodeSetJacFn";
    } else {
        if ((*flag = CVodeSetNonlinearSolver(mem, cv->nls_fixed))) return "CVodeSetNonlinearSolver";
        if ((*flag = SUNNonlinSolSetConvTestFn(cv->nls_fixed, fixed_point_converged, fi)))
            return "SUNNonlinSolSetConvTestFn";
    }
    if ((*flag = CVodeSetMaxNumSteps(mem, FMU_MAX_INTERNAL_STEPS))) return "CVodeSetMaxNumSteps";
    if (fi->max_step > 0.0 && (*flag = CVodeSetMaxStep(mem, fi->max_step))) return "CVodeSetMaxStep";
    if (cv->nroots) {
        if ((*flag = CVodeRootInit(mem, cv->nroots, roots))) return "CVodeRootInit";
        CVodeSetNoInactiveRootWarn(mem);
        /* Every indicator is positive in its mode and ends it where it falls through 0 (a joint stops, slips,
         * reaches a stop, leaves one). One that starts at 0 and rises (a joint leaving a bound it was set on)
         * is no event: CVODE reports decreasing crossings only. (rootsfound holds the directions: CVODE copies
         * them.) */
        for (int k = 0; k < cv->nroots; ++k) cv->rootsfound[k] = -1;
        if ((*flag = CVodeSetRootDirection(mem, cv->rootsfound))) return "CVodeSetRootDirection";
    }
    *flag = 0;
    return NULL;
}

int fmu_integrator_create(fmu_instance *fi)
{
    fmu_integrator_free(fi);
    const int n = fi->n, nx = 2 * n;
    struct fmu_integrator *cv = calloc(1, sizeof *cv);
    if (!cv) return fail(fi, "allocation", -1);
    fi->cv = cv;
    int flag;
    if ((flag = SUNContext_Create(MANIP_COMM_NULL, &cv->ctx))) return fail(fi, "SUNContext_Create", flag);
#if SUNDIALS_VERSION_MAJOR >= 7
    SUNContext_ClearErrHandlers(cv->ctx);
    SUNContext_PushErrHandler(cv->ctx, err_handler, fi);
#endif
    cv->y = N_VNew_Serial(nx, cv->ctx);
    if (!cv->y) return fail(fi, "N_VNew_Serial", -1);
#if !defined(MANIP_NO_SUNDIALS_KERNELS) /* bench: CMake -DMANIP_SUNDIALS_KERNELS=OFF */
    fmu_fast_nvector(cv->y);
#endif
    double *x = N_VGetArrayPointer(cv->y);
    memcpy(x, fi->q, (size_t)n * sizeof(double));
    memcpy(x + n, fi->qd, (size_t)n * sizeof(double));
    cv->A = SUNDenseMatrix(nx, nx, cv->ctx);
    if (!cv->A) return fail(fi, "SUNDenseMatrix", -1);
#if !defined(MANIP_NO_SUNDIALS_KERNELS) /* bench: CMake -DMANIP_SUNDIALS_KERNELS=OFF */
    fmu_fast_dense_matrix(cv->A);
#endif
    cv->LS = SUNLinSol_Dense(cv->y, cv->A, cv->ctx);
    if (!cv->LS) return fail(fi, "SUNLinSol_Dense", -1);
#if !defined(MANIP_NO_SUNDIALS_KERNELS) /* bench: CMake -DMANIP_SUNDIALS_KERNELS=OFF */
    fmu_fast_dense_solver(cv->LS);
#endif
    cv->jac_work = calloc(2 * (size_t)n * n + (size_t)n, sizeof(double));
    cv->u_end = calloc((size_t)n + 6, sizeof(double));
    cv->free_index = calloc((size_t)n, sizeof(int));
    cv->stuck_resp = calloc((size_t)n, sizeof(int));
    cv->M = calloc((size_t)n * n, sizeof(double));
    cv->L_resp = calloc((size_t)n * n, sizeof(double));
    cv->q_resp = calloc((size_t)n, sizeof(double));
    cv->T_resp = calloc((size_t)n * n, sizeof(double));
    cv->lim_index = calloc((size_t)n, sizeof(int));
    if (!cv->jac_work || !cv->u_end || !cv->free_index || !cv->stuck_resp || !cv->M || !cv->L_resp || !cv->q_resp ||
        !cv->T_resp || !cv->lim_index)
        return fail(fi, "allocation", -1);
    cv->nfric = fi->friction_model == FMU_FRICTION_STICK_SLIP ? n : 0;
    cv->nlim = 0;
    for (int i = 0; i < n; ++i)
        if (isfinite(fi->model->joint[i].lower) || isfinite(fi->model->joint[i].upper)) cv->lim_index[cv->nlim++] = i;
    cv->nroots = cv->nfric + cv->nlim;
    if (cv->nroots) {
        cv->rootsfound = calloc((size_t)cv->nroots, sizeof(int));
        cv->mode0 = calloc(3 * (size_t)n, sizeof(int));
        cv->state0 = calloc(3 * (size_t)n, sizeof(double));
        cv->rhs_tau_f = calloc((size_t)n, sizeof(double));
        if (!cv->rootsfound || !cv->mode0 || !cv->state0 || !cv->rhs_tau_f) return fail(fi, "allocation", -1);
    }
    const char *what;
    if (fi->integrator_kind == FMU_INTEGRATOR_ADAMS) {
        /* two CVODEs: fixed-point iteration (integrating first) and Newton (choose_solver) */
        cv->nls_fixed = SUNNonlinSol_FixedPoint(cv->y, 0, cv->ctx);
        cv->stiff_work = calloc(2 * (size_t)n * n, sizeof(double));
        if (!cv->nls_fixed || !cv->stiff_work) return fail(fi, "allocation", -1);
        if ((what = cvode_memory(fi, CV_ADAMS, 1, &cv->mem_spare, &flag)) ||
            (what = cvode_memory(fi, CV_ADAMS, 0, &cv->mem, &flag)))
            return fail(fi, what, flag);
    } else {
        if ((what = cvode_memory(fi, CV_BDF, 1, &cv->mem, &flag))) return fail(fi, what, flag);
        cv->newton = 1;
    }
    cv->t = cv->t_checked = fi->time;
    cv->restart = 0;
    return 0;
}

/* ---- Adams' nonlinear solver ------------------------------------------------------------------------ */

/* CVODE's steps since the integrator was created, over all its CVODEs and re-initializations. */
static long total_steps(const struct fmu_integrator *cv)
{
    long nst = 0;
    CVodeGetNumSteps(cv->mem, &nst);
    return nst + cv->stats[FMU_STAT_STEPS];
}

/* Adams integrates with Newton (newton = 1) or fixed-point iteration: the CVODE of that solver becomes the active
 * one, and the next step restarts it. (One CVODE for both would keep a linear solver attached under fixed-point
 * iteration, and with it a convergence rate from Newton's steps that no restart resets: runs restored from a state
 * would not continue bitwise.) Its counters from when it was last active, already in stats, start over. */
static int use_solver(fmu_instance *fi, int newton)
{
    struct fmu_integrator *cv = fi->cv;
    cv->side_checks = 0;
    if (cv->newton == newton) return 0;
    long v[FMU_NSTATS];
    cvode_counters(cv, v);
    for (int k = 0; k < FMU_NSTATS; ++k) cv->stats[k] += v[k];
    void *mem = cv->mem;
    cv->mem = cv->mem_spare;
    cv->mem_spare = mem;
    const int flag = CVodeReInit(cv->mem, cv->t, cv->y);
    if (flag) {
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "CVodeReInit failed (flag %d) at t = %g", flag, cv->t);
        return -1;
    }
    cvode_counters(cv, v); /* a linear solver's counters start over only at its CVODE's next step */
    for (int k = 0; k < FMU_NSTATS; ++k) cv->stats[k] -= v[k];
    cv->newton = newton;
    cv->restart = 1;
    return 0;
}

/* M(q) into cv->M, and the Cholesky factor L (nf x nf) of M_FF, the mass matrix of the joints free in the current
 * mode (neither stuck nor on a stop), whose indices go into free_index. Returns nf, or -1. */
static int factor_free_mass(fmu_instance *fi, const double *q, int *free_index, double *L)
{
    struct fmu_integrator *cv = fi->cv;
    const int n = fi->n;
    if (manip_mass_matrix(fi->model, q, cv->M)) return -1;
    int nf = 0;
    for (int i = 0; i < n; ++i)
        if (!fi->stuck[i] && !fi->at_limit[i]) free_index[nf++] = i;
    for (int a = 0; a < nf; ++a)
        for (int b = 0; b < nf; ++b) L[a * nf + b] = cv->M[free_index[a] * n + free_index[b]];
    return chol_factor(L, nf, nf) ? -1 : nf;
}

/* The arm's damping rate rho = |M_FF^-1 D_F|_inf at (q, qd) in the current mode: D = d tau_f / d qd, the
 * friction's slope on each free joint (viscous, Stribeck and tanh terms), M_FF the free joints' mass matrix. It
 * bounds the fastest decay of qd' = M^-1 (tau - V - G - tau_f(qd)); the arm's other rates (gravity's and
 * the velocity terms' stiffness, sqrt |M^-1 dG/dq| and |M^-1 dV/dqd| ~ |qd|) are slower at an arm's usual speeds. */
static int damping_rate(fmu_instance *fi, const double *q, const double *qd, double *rho)
{
    int free_index[MANIP_MAX_DOF];
    double *L = fi->cv->stiff_work, *X = L + (size_t)fi->n * fi->n;
    const int nf = factor_free_mass(fi, q, free_index, L);
    if (nf < 0) return -1;
    for (int a = 0; a < nf; ++a) /* X = D_F, then M_FF^-1 D_F */
        for (int b = 0; b < nf; ++b) {
            const int i = free_index[b];
            X[a * nf + b] = a != b ? 0.0 : fabs(manip_friction_slope(&fi->model->joint[i].friction,
                                                                     fi->friction_model, qd[i], fi->dir[i]));
        }
    chol_solve_rows(L, nf, nf, X, nf, nf);
    *rho = 0.0;
    for (int a = 0; a < nf; ++a) {
        double row = 0.0;
        for (int b = 0; b < nf; ++b) row += fabs(X[a * nf + b]);
        *rho = fmax(*rho, row);
    }
    return 0;
}

/* Every FMU_STIFF_STEPS of CVODE's steps, at a communication point, Adams takes the nonlinear solver that suits
 * its mean step h since the last check: fixed-point iteration needs neither Jacobian nor LU and converges fast
 * where h rho is small; as h rho grows its iteration error inflates CVODE's error estimate, and its steps stall
 * (at h rho ~ 0.3-0.5) where Newton's grow on: the arm is stiff, and Newton on the analytic Jacobian takes over.
 * Hysteresis: fixed point hands over above FMU_STIFF_ABOVE at three checks in a row, Newton hands back below
 * FMU_STIFF_BELOW at two (docs/fmu.md has the measurements). A window with an event's restart is skipped. A switch
 * restarts CVODE (use_solver). */
#define FMU_STIFF_STEPS 16
#define FMU_STIFF_ABOVE 0.07
#define FMU_STIFF_BELOW 0.025
static int choose_solver(fmu_instance *fi)
{
    struct fmu_integrator *cv = fi->cv;
    const long nst = total_steps(cv);
    if (!cv->mem_spare || nst - cv->steps_checked < FMU_STIFF_STEPS) return 0;
    const double h = (fi->time - cv->t_checked) / (double)(nst - cv->steps_checked); /* the steps' mean */
    cv->steps_checked = nst;
    cv->t_checked = fi->time;
    if (cv->stats[FMU_STAT_REINITS] != cv->reinits_checked) { /* h is still growing from an event's restart */
        cv->reinits_checked = cv->stats[FMU_STAT_REINITS];
        return 0;
    }
    double rho;
    if (damping_rate(fi, fi->q, fi->qd, &rho)) return 0; /* keep the solver */
    const double hr = h * rho;
    const int other = cv->newton ? hr < FMU_STIFF_BELOW : hr > FMU_STIFF_ABOVE;
    if (!other) { cv->side_checks = 0; return 0; }
    if (++cv->side_checks < (cv->newton ? 2 : 3)) return 0;
    fmu_log(fi, FMU_OK, LOG_SOLVER, "t = %.9g: h rho = %.3g: Adams continues with %s", fi->time, hr,
            cv->newton ? "fixed-point iteration" : "Newton's method (the arm is stiff)");
    ++cv->switches;
    return use_solver(fi, !cv->newton);
}

/* A restart (a state saved or restored, parameters set) also forgets torque_response's span, and Adams starts
 * over with fixed-point iteration: a run and any run restored from the same state then continue from the same
 * history, and agree bitwise. */
int fmu_integrator_restart(fmu_instance *fi)
{
    struct fmu_integrator *cv = fi->cv;
    if (!cv) return 0;
    cv->restart = 1;
    cv->resp_valid = cv->resp_factored = cv->resp_points = cv->resp_quick = 0;
    if (!cv->mem_spare) return 0;
    cv->fp_gamma = 0.0; /* the fixed-point iteration's rate starts over */
    /* Adams starts over with fixed-point iteration, its next check FMU_STIFF_STEPS steps on */
    cv->steps_checked = total_steps(cv);
    cv->t_checked = fi->time;
    return use_solver(fi, 0);
}

/* A root: CVODE's root information as the joints' events (events.c), on CVODE's state. */
static int handle_roots(fmu_instance *fi, double t)
{
    struct fmu_integrator *cv = fi->cv;
    const int n = fi->n;
    double *x = N_VGetArrayPointer(cv->y);
    memcpy(fi->q, x, (size_t)n * sizeof(double));
    memcpy(fi->qd, x + n, (size_t)n * sizeof(double));
    CVodeGetRootInfo(cv->mem, cv->rootsfound);
    int friction[MANIP_MAX_DOF] = {0}, stop[MANIP_MAX_DOF] = {0};
    for (int i = 0; i < cv->nfric; ++i) friction[i] = cv->rootsfound[i] != 0;
    for (int k = 0; k < cv->nlim; ++k) stop[cv->lim_index[k]] = cv->rootsfound[cv->nfric + k] != 0;
    if (fmu_handle_events(fi, t, friction, stop)) return -1;
    memcpy(x, fi->q, (size_t)n * sizeof(double));
    memcpy(x + n, fi->qd, (size_t)n * sizeof(double));
    return 0;
}

/* Inputs change at communication points (fmu_check_modes): a changed mode restarts CVODE. */
static int check_modes_at_step_start(fmu_instance *fi)
{
    int changed = 0;
    if (fmu_check_modes(fi, &changed)) return -1;
    if (changed) fi->cv->restart = 1;
    return 0;
}


/* Events change q, qd and the mode during a step: keep the step's start to undo it. */
static void save_step_start(fmu_instance *fi)
{
    struct fmu_integrator *cv = fi->cv;
    const size_t n = (size_t)fi->n;
    memcpy(cv->state0, fi->q, n * sizeof(double));
    memcpy(cv->state0 + n, fi->qd, n * sizeof(double));
    memcpy(cv->state0 + 2 * n, fi->dir, n * sizeof(double));
    memcpy(cv->mode0, fi->stuck, n * sizeof(int));
    memcpy(cv->mode0 + n, fi->starting, n * sizeof(int));
    memcpy(cv->mode0 + 2 * n, fi->at_limit, n * sizeof(int));
    cv->limit_events0 = fi->limit_events;
}

/* Back to the step's start (q, qd and, with events, the mode and the event counts); CVODE restarts there. */
static void undo_step(fmu_instance *fi, int events0)
{
    struct fmu_integrator *cv = fi->cv;
    const size_t n = (size_t)fi->n;
    cv->restart = 1;
    if (!cv->nroots) return; /* q, qd change only at events: they still hold the step's start */
    memcpy(fi->q, cv->state0, n * sizeof(double));
    memcpy(fi->qd, cv->state0 + n, n * sizeof(double));
    memcpy(fi->dir, cv->state0 + 2 * n, n * sizeof(double));
    memcpy(fi->stuck, cv->mode0, n * sizeof(int));
    memcpy(fi->starting, cv->mode0 + n, n * sizeof(int));
    memcpy(fi->at_limit, cv->mode0 + 2 * n, n * sizeof(int));
    fi->friction_events = events0;
    fi->limit_events = cv->limit_events0;
}

/* How far q may move from where M_FF was factored before torque_response factors it again. */
#define FMU_RESPONSE_DQ 1e-2
/* A span of q (within FMU_RESPONSE_DQ, one mode) that lasted fewer communication points than this is quick:
 * a factor of M_FF (CRBA and Cholesky, about four times aba_responds' cost) would not pay for itself. */
#define FMU_RESPONSE_SPAN 8

/* torque_response's dqdd, with every joint free, from the articulated inertias of the last ABA call
 * (manip_aba_response: exact at that call's q), where that call was in this mode within FMU_RESPONSE_DQ of q.
 * At a communication point that is one of CVODE's last right-hand sides: M need not be factored. */
static int aba_responds(fmu_instance *fi, const double *q, const double *dtau, double *dqdd)
{
    const int n = fi->n;
    for (int i = 0; i < n; ++i)
        if (fi->stuck[i] || fi->at_limit[i]) return 0;
    double q_f[MANIP_MAX_DOF];
    int locked_f[MANIP_MAX_DOF];
    if (manip_aba_response(fi->model, dtau, dqdd, NULL, q_f, locked_f)) return 0;
    for (int i = 0; i < n; ++i)
        if (locked_f[i] || fabs(q[i] - q_f[i]) > FMU_RESPONSE_DQ) return 0;
    return 1;
}

/* M_FF(q) for mode fi->stuck | fi->at_limit, Cholesky-factored, and with it T = M_LF M_FF^-1 for the stuck rows
 * (modes_hold's); the span restarts at q. */
static int factor_response(fmu_instance *fi, const double *q)
{
    struct fmu_integrator *cv = fi->cv;
    const int n = fi->n;
    cv->resp_valid = 0;
    const int nf = factor_free_mass(fi, q, cv->free_index, cv->L_resp);
    if (nf < 0) return -1;
    cv->nfree = nf;
    for (int l = 0; l < n; ++l) { /* row l of T: M_FF^-1 M_Fl, M being symmetric (stuck rows: modes_hold's) */
        double *T = cv->T_resp + (size_t)l * n, t[MANIP_MAX_DOF];
        for (int i = 0; i < n; ++i) T[i] = 0.0;
        if (!cv->nfric || !fi->stuck[l]) continue;
        for (int a = 0; a < nf; ++a) t[a] = cv->M[cv->free_index[a] * n + l];
        chol_solve(cv->L_resp, nf, nf, t);
        for (int a = 0; a < nf; ++a) T[cv->free_index[a]] = t[a];
    }
    memcpy(cv->q_resp, q, (size_t)n * sizeof(double));
    cv->resp_valid = cv->resp_factored = 1;
    return 0;
}

/* dqdd = M_FF(q)^-1 dtau_F on the free joints, 0 on the locked ones: the change of qdd when the
 * applied torque changes by dtau at the same state (tau = M qdd + V + G + tau_f, and neither V, G nor a
 * sliding joint's friction depends on tau; a locked joint has qdd = 0, and the free ones see M_FF).
 * It is used for a correction, to about FMU_RESPONSE_DQ's relative accuracy: points within that of q_resp,
 * in one mode, form a span. A span factors M_FF once and serves its points from the factor (factor_response),
 * except after a quick span (q moves fast), where with every joint free the last ABA call answers
 * (aba_responds: two O(n) passes) and nothing is factored. */
static int torque_response(fmu_instance *fi, const double *q, const double *dtau, double *dqdd)
{
    struct fmu_integrator *cv = fi->cv;
    const int n = fi->n;
    int in_span = cv->resp_valid;
    for (int i = 0; i < n && in_span; ++i)
        if ((fi->stuck[i] || fi->at_limit[i]) != cv->stuck_resp[i] || fabs(q[i] - cv->q_resp[i]) > FMU_RESPONSE_DQ)
            in_span = 0;
    if (!in_span) {
        cv->resp_quick = cv->resp_valid && cv->resp_points < FMU_RESPONSE_SPAN;
        memcpy(cv->q_resp, q, (size_t)n * sizeof(double));
        for (int i = 0; i < n; ++i) cv->stuck_resp[i] = fi->stuck[i] || fi->at_limit[i];
        cv->resp_valid = 1;
        cv->resp_factored = cv->resp_points = 0;
    }
    ++cv->resp_points;
    if (!cv->resp_factored && cv->resp_quick && aba_responds(fi, q, dtau, dqdd)) {
        ++cv->aba_responses;
        return 0;
    }
    if (!cv->resp_factored && factor_response(fi, q)) return -1;
    double b[MANIP_MAX_DOF];
    for (int a = 0; a < cv->nfree; ++a) b[a] = dtau[cv->free_index[a]];
    chol_solve(cv->L_resp, cv->nfree, cv->nfree, b);
    for (int i = 0; i < n; ++i) dqdd[i] = 0.0;
    for (int a = 0; a < cv->nfree; ++a) dqdd[cv->free_index[a]] = b[a];
    return 0;
}

/* The jump of the inputs at this communication point, du = u(t_k) - u_end (n + 6 values: held inputs that
 * changed; extrapolated ones land within O(h^2) of the new values). Returns whether any is nonzero. */
static int input_jump(const fmu_instance *fi, double *du)
{
    fmu_input_values(fi, 0.0, du, du + fi->n);
    int jumped = 0;
    for (int k = 0; k < fi->n + 6; ++k) jumped |= (du[k] -= fi->cv->u_end[k]) != 0.0;
    return jumped;
}

/* The jump of the applied torque tau + J(q)^T [f_ext; n_ext] for the input jump du. */
static int torque_jump(fmu_instance *fi, const double *q, const double *du, double *dtau)
{
    const int n = fi->n;
    int wrench = 0;
    for (int i = 0; i < n; ++i) dtau[i] = du[i];
    for (int k = n; k < n + 6; ++k) wrench |= du[k] != 0.0;
    return wrench ? fmu_add_wrench_torque(fi, q, du + n, dtau) : 0;
}

/* What the inputs' jump at a communication point does, on CVODE's history at that point: the applied torque's
 * jump dtau and the free joints' response dqdd = M_FF^-1 dtau_F (torque_response), computed once for the mode
 * check (modes_hold) and the history's correction (absorb_input_jump). */
typedef struct {
    int jumped;   /* the inputs differ from those the last step ended with */
    int known;    /* dtau, dqdd and the history's z1 and h hold */
    double dtau[MANIP_MAX_DOF], dqdd[MANIP_MAX_DOF];
    N_Vector z1;  /* CVODE's Nordsieck z1 = h x'(t_n) */
    double h;     /* CVODE's last step */
} input_step;

static void prepare_input_step(fmu_instance *fi, input_step *js)
{
    struct fmu_integrator *cv = fi->cv;
    double du[MANIP_MAX_DOF + 6];
    js->known = 0;
    js->jumped = input_jump(fi, du);
    if (!js->jumped) return;
    long nst = 0;
    CVodeGetNumSteps(cv->mem, &nst);
    if (nst == 0) return; /* (re)initialized: CVODE's first step starts from f itself */
    sunrealtype tn, gamma, rl1, h;
    N_Vector z0, yn, fn, z1;
    void *user;
    if (CVodeGetNonlinearSystemData(cv->mem, &tn, &z0, &yn, &fn, &gamma, &rl1, &z1, &user) ||
        CVodeGetLastStep(cv->mem, &h))
        return;
    if (fabs(tn - fi->time) > 1e-12 * (fabs(tn) + fabs(h))) return; /* not at this point: leave it */
    const double *q = N_VGetArrayPointer(z0);
    if (torque_jump(fi, q, du, js->dtau) || torque_response(fi, q, js->dtau, js->dqdd))
        return; /* could not evaluate: CVODE's own step control and the full mode check cope */
    js->z1 = z1;
    js->h = h;
    js->known = 1;
}

/* The stick-slip check at a communication point without its locked-ABA solve (select_modes): whether every
 * stuck joint still holds under the new inputs, decided from the last right-hand side. That one was evaluated at
 * this point's time in this mode with the old inputs, at CVODE's last Newton iterate (as in reuse_rhs_friction);
 * a stuck joint's holding torque is affine in the applied torque,
 *   tau_f,L = tau_L - (V + G)_L - M_LF qdd_F,  qdd_F = M_FF^-1 (tau_F - (V + G)_F - tau_f,F),
 * so the jump moves it by dtau_L - T dtau_F, T = M_LF M_FF^-1 (torque_response's, from up to FMU_RESPONSE_DQ
 * away). Where each joint's margin to its static limit exceeds FMU_REUSE_MARGIN of it plus the whole of
 * |T| |dtau_F| (so that T could be wrong by 100 %), select_modes would keep the mode: it changes nothing then
 * (every free joint moves in its direction, none is on a stop). Anything else is checked in full. Were a
 * decision ever wrong, the stuck joint's indicator at the next step's end is computed in the new inputs and
 * CVODE's root finder puts the slip at this point, to its tolerance. */
static int modes_hold(fmu_instance *fi, const input_step *js)
{
    struct fmu_integrator *cv = fi->cv;
    const int n = fi->n;
    if (!cv->nfric || !fmu_count_locked(fi)) return 0; /* no stick-slip modes, or nothing locked: no solve to save */
    if (!cv->rhs_valid || cv->rhs_t != fi->time || (js->jumped && !js->known)) return 0;
    for (int i = 0; i < n; ++i) {
        if (fi->at_limit[i]) return 0;
        if (fi->stuck[i] ? fi->qd[i] != 0.0 || fi->starting[i] : !(fi->dir[i] * fi->qd[i] > 0.0)) return 0;
    }
    for (int l = 0; l < n; ++l) {
        if (!fi->stuck[l]) continue;
        double tau_f = cv->rhs_tau_f[l], unsure = 0.0;
        if (js->jumped) {
            const double *T = cv->T_resp + (size_t)l * n;
            double shared = 0.0;
            for (int f = 0; f < n; ++f) {
                shared += T[f] * js->dtau[f];
                unsure += fabs(T[f] * js->dtau[f]);
            }
            tau_f += js->dtau[l] - shared;
        }
        const double limit = fi->model->joint[l].friction.static_;
        if (!clear_of_limit(limit, tau_f, unsure)) return 0;
    }
    ++cv->modes_kept;
    return 1;
}

/* Held inputs jump at a communication point, and qdd jumps with them. CVODE's Nordsieck history
 * z_j = h^j x^(j)(t_n) / j! still holds the old x' = (qd, qdd): the next step's predictor is off by
 * about h |dqdd|, so its error test fails or cuts the step, at every communication point. A restart
 * would drop to order 1. Instead the history takes the new first derivative, z_1 += h (0, dqdd) with
 * dqdd = M_FF^-1 dtau: what stays inconsistent (z_2 and up, O(h^2 |dqdd|), and M_FF's error) the error
 * test still measures. CVodeGetNonlinearSystemData hands out z_0 and z_1 themselves. */
static void absorb_input_jump(fmu_instance *fi, const input_step *js)
{
    if (!js->known) return;
    double *z = N_VGetArrayPointer(js->z1);
    for (int i = 0; i < fi->n; ++i) z[fi->n + i] += js->h * js->dqdd[i];
    ++fi->cv->jumps;
}

/* CVODE returned tret from within its last step [t_n - h, t_n] (into *tn, *hu), a step of this communication
 * step's. */
static int within_last_step(const fmu_instance *fi, double tret, double t_end, sunrealtype *tn, sunrealtype *hu)
{
    *tn = *hu = 0.0;
    if (CVodeGetCurrentTime(fi->cv->mem, tn) || CVodeGetLastStep(fi->cv->mem, hu)) return 0;
    const double span = t_end - fi->time, fuzz = 1e-12 * (fabs(t_end) + span);
    return isfinite(*tn) && *hu > 0.0 && *hu <= span + fuzz && tret <= *tn + fuzz && tret >= *tn - *hu - fuzz;
}

fmu_status fmu_integrate(fmu_instance *fi, double t_end, double *last_time)
{
    struct fmu_integrator *cv = fi->cv;
    const int n = fi->n;
    double *x = N_VGetArrayPointer(cv->y);
    int flag, events = 0, retried = 0;
    const int events0 = fi->friction_events;
    if (cv->nroots) save_step_start(fi);
retry:;
    input_step js; /* its arrays (MANIP_MAX_DOF each) are filled where known is set */
    js.jumped = js.known = 0;
    const int continuing = !cv->restart && cv->t == fi->time;
    if (continuing) prepare_input_step(fi, &js);
    if (cv->nroots && !(continuing && modes_hold(fi, &js)) && check_modes_at_step_start(fi)) return FMU_ERROR;
    if (cv->restart || cv->t != fi->time) {
        memcpy(x, fi->q, (size_t)n * sizeof(double));
        memcpy(x + n, fi->qd, (size_t)n * sizeof(double));
        if (reinit(fi, fi->time)) return FMU_ERROR;
        cv->restart = 0;
    }
    else
        absorb_input_jump(fi, &js);
    if ((flag = CVodeSetStopTime(cv->mem, t_end))) {
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "CVodeSetStopTime failed (flag %d)", flag);
        return FMU_ERROR;
    }
    while (cv->t < t_end) {
        sunrealtype tret = cv->t;
        flag = CVode(cv->mem, t_end, cv->y, &tret, CV_NORMAL);
        if (flag < 0 && !retried && (flag == CV_ERR_FAILURE || flag == CV_CONV_FAILURE)) {
            /* CVODE's history runs up to a jump of the held inputs at the step's start: at tight
             * tolerances its error test can then fail down to the smallest step. Restart it at the
             * step's start, where its first step sees only the new inputs, and try the step once more. */
            fmu_log(fi, FMU_OK, LOG_SOLVER, "CVODE failed with %s at t = %.9g in the step [%.9g, %.9g]: "
                    "step retried after a restart at its start", CVodeGetReturnFlagName(flag), (double)tret,
                    fi->time, t_end);
            undo_step(fi, events0);
            retried = 1;
            events = 0;
            goto retry;
        }
        if (flag < 0) {
            /* roll back to the start of the step; the instance stays usable */
            fmu_log(fi, FMU_DISCARD, LOG_STATUS_DISCARD, "CVODE failed with %s (flag %d) at t = %.9g in the step "
                    "[%.9g, %.9g]: step discarded", CVodeGetReturnFlagName(flag), flag, (double)tret, fi->time, t_end);
            undo_step(fi, events0);
            if (last_time) *last_time = fi->time;
            return FMU_DISCARD;
        }
        sunrealtype tn, hu;
        if (!within_last_step(fi, tret, t_end, &tn, &hu)) {
            /* an overflowing motion can leave CVODE's step size at 0 or beyond any bound, and CVODE then returns
             * a time its last step did not reach, with a state it could not interpolate */
            fmu_log(fi, FMU_DISCARD, LOG_STATUS_DISCARD, "CVODE lost its step size (h = %g at t = %.9g) and returned "
                    "t = %.9g in the step [%.9g, %.9g]: step discarded", (double)hu, (double)tn, (double)tret,
                    fi->time, t_end);
            undo_step(fi, events0);
            if (last_time) *last_time = fi->time;
            return FMU_DISCARD;
        }
        cv->t = tret;
        if (flag == CV_ROOT_RETURN) {
            if (++events > FMU_MAX_EVENTS_PER_STEP) {
                fmu_log(fi, FMU_DISCARD, LOG_STATUS_DISCARD, "more than %d friction and stop events in one step at t = %.9g",
                        FMU_MAX_EVENTS_PER_STEP, (double)tret);
                undo_step(fi, events0);
                if (last_time) *last_time = fi->time;
                return FMU_DISCARD;
            }
            if (handle_roots(fi, tret)) {
                fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "event handling failed at t = %.9g: %s",
                        (double)tret, manip_error(fi->model));
                return FMU_ERROR;
            }
            if (reinit(fi, tret) || CVodeSetStopTime(cv->mem, t_end)) return FMU_ERROR;
        }
    }
    memcpy(fi->q, x, (size_t)n * sizeof(double));
    memcpy(fi->qd, x + n, (size_t)n * sizeof(double));
    fmu_update_starting(fi);
    fmu_input_values(fi, t_end - fi->time, cv->u_end, cv->u_end + n); /* for input_jump */
    fi->time = t_end;
    cv->t = t_end;
    if (choose_solver(fi)) return FMU_ERROR;
    if (last_time) *last_time = t_end;
    return FMU_OK;
}

void fmu_integrator_stats(const fmu_instance *fi, long out[FMU_NSTATS])
{
    for (int k = 0; k < FMU_NSTATS; ++k) out[k] = 0;
    const struct fmu_integrator *cv = fi->cv;
    if (!cv) return;
    cvode_counters(cv, out);
    for (int k = 0; k < FMU_NSTATS; ++k) out[k] += cv->stats[k];
    out[FMU_STAT_ROOTS_REUSED] = cv->reused;
    out[FMU_STAT_INPUT_JUMPS] = cv->jumps;
    out[FMU_STAT_MODES_KEPT] = cv->modes_kept;
    out[FMU_STAT_ABA_RESPONSES] = cv->aba_responses;
    out[FMU_STAT_SOLVER_SWITCHES] = cv->switches;
}
