/*
 * integrator.c: the forward dynamics x' = f(x), x = (q, qd), integrated by
 * SUNDIALS CVODE (BDF + dense direct Newton by default, or Adams), with the
 * stick-slip transitions as state events found by CVODE's root finder.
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

#if SUNDIALS_VERSION_MAJOR >= 7
#define MANIP_COMM_NULL SUN_COMM_NULL
#else
#define MANIP_COMM_NULL NULL
typedef int SUNErrCode;
#endif

struct fmu_integrator {
    SUNContext ctx;
    void *mem;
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
    /* M_FF(q_resp), the mass matrix of the joints free in mode stuck_resp, Cholesky-factored (see
     * torque_response): nfree, their indices, the factor (n x n storage), q_resp, stuck_resp. */
    int resp_valid, nfree;
    int *free_index, *stuck_resp;
    double *M, *L_resp, *q_resp;
    double *jac_work;    /* dqdd/dq, dqdd/dqd (n x n each) and qdd (n) of the analytic Jacobian (jacobian) */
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
    CVodeGetNumLinSolvSetups(cv->mem, &out[FMU_STAT_LU_SETUPS]);
    if (cv->A) {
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

/* ---- the right-hand side ---------------------------------------------------- */

static int any_ext(const fmu_instance *fi)
{
    for (int k = 0; k < 3; ++k)
        if (fi->f_ext[k] != 0.0 || fi->n_ext[k] != 0.0 || fi->df_ext[k] != 0.0 || fi->dn_ext[k] != 0.0) return 1;
    return 0;
}

/* The inputs at t_k + dt of the step that starts at t_k = fi->time: held, or extrapolated
 * linearly when the importer gave their derivatives, u(t) = u + du/dt (t - t_k). Into tau (n)
 * the joint torques, into w (6) the tool wrench [f_ext; n_ext]. */
static void input_values(const fmu_instance *fi, double dt, double *tau, double *w)
{
    for (int i = 0; i < fi->n; ++i) /* the actuator's effort, clipped to its limit */
        tau[i] = manip_clip_effort(&fi->model->joint[i], fi->tau[i] + fi->dtau[i] * dt);
    for (int r = 0; r < 3; ++r) {
        w[r] = fi->f_ext[r] + fi->df_ext[r] * dt;
        w[3 + r] = fi->n_ext[r] + fi->dn_ext[r] * dt;
    }
}

/* out += J(q)^T w, the joint torques of the tool wrench w = [f; n] (base coordinates). */
static int add_wrench_torque(fmu_instance *fi, const double *q, const double *w, double *out)
{
    const int n = fi->n;
    double *J = fi->scratch + 4 * (size_t)n;
    const int rc = manip_jacobian(fi->model, q, 0, J);
    if (!rc)
        for (int i = 0; i < n; ++i)
            for (int r = 0; r < 3; ++r) out[i] += J[r * n + i] * w[r] + J[(r + 3) * n + i] * w[3 + r];
    return rc;
}

/* The applied torque at time t: tau + J^T [f_ext; n_ext] into out. Scratch layout (10 n + 16
 * doubles): [0,n) applied torque, [n,2n) net torque, [2n,3n) tau_f, [3n,4n) qdd, [4n,10n) J. */
static int applied_torque(fmu_instance *fi, double t, const double *q, double *out)
{
    double w[6];
    input_values(fi, t - fi->time, out, w);
    return any_ext(fi) ? add_wrench_torque(fi, q, w, out) : 0;
}

static int count_locked(const fmu_instance *fi)
{
    int k = 0;
    for (int i = 0; i < fi->n; ++i) k += fi->stuck[i] || fi->at_limit[i];
    return k;
}

int fmu_accelerations(fmu_instance *fi, double t, const double *q, const double *qd, double *qdd, double *tau_f,
                      double *tau_limit)
{
    const int n = fi->n;
    manip_model *m = fi->model;
    double *tau = fi->scratch; /* n */
    double *tnet = fi->scratch + n;
    if (applied_torque(fi, t, q, tau)) return -1;
    if (tau_limit)
        for (int i = 0; i < n; ++i) tau_limit[i] = 0.0;
    if (count_locked(fi)) /* stuck joints or joints on a stop: ABA with them locked */
        return manip_constrained_solve(m, q, qd, tau, fi->friction_model, fi->stuck, fi->at_limit, fi->dir, qdd, tau_f,
                                       tau_limit);
    switch (fi->friction_model) {
    case FMU_FRICTION_NONE:
        for (int i = 0; i < n; ++i) tau_f[i] = 0.0;
        return manip_aba(m, q, qd, tau, qdd);
    case FMU_FRICTION_SMOOTH:
        for (int i = 0; i < n; ++i) {
            tau_f[i] = manip_friction_smooth(&m->joint[i].friction, qd[i]);
            tnet[i] = tau[i] - tau_f[i];
        }
        return manip_aba(m, q, qd, tnet, qdd);
    default: {
        for (int i = 0; i < n; ++i) { /* all sliding: the O(n) ABA, Coulomb sign from the mode */
            tau_f[i] = manip_friction_mode(&m->joint[i].friction, qd[i], fi->dir[i]);
            tnet[i] = tau[i] - tau_f[i];
        }
        return manip_aba(m, q, qd, tnet, qdd);
    }
    }
}

/* CVODE's Jacobian of rhs, analytic (fmu_src/core/fd_derivatives.c), in the current mode and inputs:
 *   d [qd; qdd] / d [q; qd] = [[0, I], [dqdd/dq, dqdd/dqd]],
 * dqdd's rows 0 for the locked joints (stuck, or on a stop), the wrench's J(q)^T w and the friction slopes
 * included. No right-hand side is evaluated for it. */
static int jacobian(sunrealtype t, N_Vector y, N_Vector fy, SUNMatrix Jm, void *user, N_Vector t1, N_Vector t2,
                    N_Vector t3)
{
    (void)fy; (void)t1; (void)t2; (void)t3;
    fmu_instance *fi = user;
    const int n = fi->n, nx = 2 * n;
    const double *x = N_VGetArrayPointer(y);
    double *dq = fi->cv->jac_work, *dqd = dq + (size_t)n * n, *qdd = dqd + (size_t)n * n;
    double tau[MANIP_MAX_DOF], w[6];
    input_values(fi, t - fi->time, tau, w);
    if (manip_fd_derivatives(fi->model, x, x + n, tau, any_ext(fi) ? w : NULL, fi->friction_model, fi->stuck,
                             fi->at_limit, fi->dir, qdd, dq, dqd, NULL, NULL))
        return 1; /* recoverable: CVODE retries with a smaller step */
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
        if (!(limit - fabs(cv->rhs_tau_f[i]) > FMU_REUSE_MARGIN * limit)) return 0;
    }
    return 1;
}

/* The velocity below which a joint released from rest counts as not yet under way. */
static double start_velocity(const fmu_instance *fi) { return 10.0 * fi->tolerance * FMU_ATOL_SCALE; }

/* A joint set on its bound by an event and moving off it starts with a distance of exactly 0, which CVODE takes
 * for a root at once, again and again: the distance indicator is offset by far less than any tolerance (a
 * joint hits when it is this far beyond its bound, and is set back on it). */
#define STOP_MARGIN 1e-12

/* The distance from a stop below which a joint that left it from rest counts as not yet off it. */
static double start_distance(const fmu_instance *fi) { return 10.0 * fi->tolerance * FMU_ATOL_SCALE; }

/* The stop indicator of a free joint: its distance to the stop (to the nearer one, scaled, for two). */
static double stop_distance(const manip_joint *J, double q)
{
    const int lo = isfinite(J->lower), hi = isfinite(J->upper);
    if (lo && hi) return J->upper > J->lower ? (J->upper - q) * (q - J->lower) / (J->upper - J->lower) : 0.0;
    return hi ? J->upper - q : q - J->lower;
}

static int roots(sunrealtype t, N_Vector y, sunrealtype *g, void *user)
{
    fmu_instance *fi = user;
    struct fmu_integrator *cv = fi->cv;
    const int n = fi->n;
    const double *x = N_VGetArrayPointer(y);
    double *tau = fi->scratch, *tau_f = fi->scratch + 2 * n, *qdd = fi->scratch + 3 * n;
    double *tau_limit = fi->scratch + 5 * n; /* [4n, 5n) is the constrained solve's; J is not needed here */
    int nlocked = count_locked(fi), on_stop = 0;
    for (int i = 0; i < n; ++i) on_stop |= fi->at_limit[i] != 0;
    if (cv->nfric && nlocked && !on_stop && reuse_rhs_friction(fi, t)) {
        memcpy(tau_f, cv->rhs_tau_f, (size_t)n * sizeof(double));
        ++cv->reused;
    }
    else if (nlocked && (applied_torque(fi, t, x, tau) ||
                         manip_constrained_solve(fi->model, x, x + n, tau, fi->friction_model, fi->stuck, fi->at_limit,
                                                 fi->dir, qdd, tau_f, tau_limit)))
        return -1;
    if (cv->nfric) {
        manip_stick_slip_indicators(fi->model, fi->stuck, fi->dir, x + n, tau_f, g);
        const double v_start = start_velocity(fi);
        for (int i = 0; i < n; ++i) {
            if (fi->starting[i] && !fi->stuck[i]) g[i] += v_start;
            if (fi->at_limit[i]) g[i] = 1.0; /* on a stop: no friction mode to leave */
        }
    }
    const double q_start = start_distance(fi);
    for (int k = 0; k < cv->nlim; ++k) {
        const int i = cv->lim_index[k];
        /* A joint that left its stop from rest (starting) creeps off it at first: its indicator has an offset, as
         * the stick-slip one of a joint released from rest. A stuck joint does not move until it slips (an event
         * of its own): its distance is constant, and 0 where friction holds it on a bound, which CVODE would
         * report as a root at every step; it has none. */
        g[cv->nfric + k] = fi->at_limit[i] ? -fi->at_limit[i] * tau_limit[i]
                           : fi->stuck[i]  ? 1.0
                                           : stop_distance(&fi->model->joint[i], x[i]) + (fi->starting[i] ? q_start : 0.0) +
                                                 STOP_MARGIN * (1.0 + fabs(x[i]));
    }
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

/* ---- setup ----------------------------------------------------------------- */

void fmu_integrator_free(fmu_instance *fi)
{
    struct fmu_integrator *cv = fi->cv;
    if (!cv) return;
    if (cv->mem) CVodeFree(&cv->mem);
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
    free(cv->jac_work);
    free(cv);
    fi->cv = NULL;
}

static int fail(fmu_instance *fi, const char *what, int flag)
{
    fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "CVODE setup failed in %s (flag %d)", what, flag);
    fmu_integrator_free(fi);
    return -1;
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
    cv->mem = CVodeCreate(fi->integrator_kind == FMU_INTEGRATOR_ADAMS ? CV_ADAMS : CV_BDF, cv->ctx);
    if (!cv->mem) return fail(fi, "CVodeCreate", -1);
#if SUNDIALS_VERSION_MAJOR < 7
    CVodeSetErrHandlerFn(cv->mem, err_handler, fi);
#endif
    if ((flag = CVodeInit(cv->mem, rhs, fi->time, cv->y))) return fail(fi, "CVodeInit", flag);
    if ((flag = CVodeSetUserData(cv->mem, fi))) return fail(fi, "CVodeSetUserData", flag);
    if ((flag = CVodeSStolerances(cv->mem, fi->tolerance, fi->tolerance * FMU_ATOL_SCALE)))
        return fail(fi, "CVodeSStolerances", flag);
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
    if ((flag = CVodeSetLinearSolver(cv->mem, cv->LS, cv->A))) return fail(fi, "CVodeSetLinearSolver", flag);
    cv->jac_work = calloc(2 * (size_t)n * n + (size_t)n, sizeof(double));
    if (!cv->jac_work) return fail(fi, "allocation", -1);
    if ((flag = CVodeSetJacFn(cv->mem, jacobian))) return fail(fi, "CVodeSetJacFn", flag);
    if ((flag = CVodeSetMaxNumSteps(cv->mem, FMU_MAX_INTERNAL_STEPS))) return fail(fi, "CVodeSetMaxNumSteps", flag);
    if (fi->max_step > 0.0 && (flag = CVodeSetMaxStep(cv->mem, fi->max_step)))
        return fail(fi, "CVodeSetMaxStep", flag);
    cv->u_end = calloc((size_t)n + 6, sizeof(double));
    cv->free_index = calloc((size_t)n, sizeof(int));
    cv->stuck_resp = calloc((size_t)n, sizeof(int));
    cv->M = calloc((size_t)n * n, sizeof(double));
    cv->L_resp = calloc((size_t)n * n, sizeof(double));
    cv->q_resp = calloc((size_t)n, sizeof(double));
    if (!cv->u_end || !cv->free_index || !cv->stuck_resp || !cv->M || !cv->L_resp || !cv->q_resp) return fail(fi, "allocation", -1);
    cv->nfric = fi->friction_model == FMU_FRICTION_STICK_SLIP ? n : 0;
    cv->lim_index = calloc((size_t)n, sizeof(int));
    if (!cv->lim_index) return fail(fi, "allocation", -1);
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
        if ((flag = CVodeRootInit(cv->mem, cv->nroots, roots))) return fail(fi, "CVodeRootInit", flag);
        CVodeSetNoInactiveRootWarn(cv->mem);
        /* Every indicator is positive in its mode and ends it where it falls through 0 (a joint stops, slips,
         * reaches a stop, leaves one). One that starts at 0 and rises (a joint leaving a bound it was set on)
         * is no event: CVODE reports decreasing crossings only. */
        int *down = calloc((size_t)cv->nroots, sizeof(int));
        if (!down) return fail(fi, "allocation", -1);
        for (int k = 0; k < cv->nroots; ++k) down[k] = -1;
        flag = CVodeSetRootDirection(cv->mem, down);
        free(down);
        if (flag) return fail(fi, "CVodeSetRootDirection", flag);
    }
    cv->t = fi->time;
    cv->restart = 0;
    return 0;
}

int fmu_integrator_restart(fmu_instance *fi)
{
    if (fi->cv) fi->cv->restart = 1;
    return 0;
}

/* The stop joint i touches at q: +1 its upper bound, -1 its lower bound, 0 neither; where lower = upper,
 * the one that `toward` points at. */
static int touching(const manip_joint *J, double q, double toward)
{
    if (q >= J->upper && q <= J->lower) return toward < 0.0 ? -1 : 1;
    return q >= J->upper ? 1 : (q <= J->lower ? -1 : 0);
}

static const char *side_name(int side) { return side > 0 ? "upper" : "lower"; }

/* A consistent mode at the current (q, qd): at initialization, after events, and where the inputs jump.
 * Moving joints are free. A free joint at rest on a bound that it accelerates into comes to rest on the
 * stop. Of the rest, the most violated condition is fixed first, one at a time: a stuck joint whose friction
 * exceeds its static limit slips (onto the stop if it slips into one), and a joint on a stop whose reaction
 * would pull it onto the stop leaves it (to be held by friction if it can). Writes the number of joints
 * that slipped into *released and whether any mode changed into *changed (either may be NULL). Joints that
 * left their stop at this event (left_stop, may be NULL) or slip off it are not put back on it: their
 * acceleration off the stop is what the root found, and the rounding of qdd at the root is not. */
static int select_modes(fmu_instance *fi, double t, const int *left_stop, int *released, int *changed)
{
    const int n = fi->n;
    manip_model *m = fi->model;
    double *tau = fi->scratch, *tau_f = fi->scratch + 2 * n, *qdd = fi->scratch + 3 * n;
    double *tau_limit = fi->scratch + 5 * n;
    const int stick = fi->friction_model == FMU_FRICTION_STICK_SLIP;
    int was_stuck[MANIP_MAX_DOF], slipped[MANIP_MAX_DOF], left[MANIP_MAX_DOF], count = 0, change = 0, settled = 0;
    memcpy(was_stuck, fi->stuck, (size_t)n * sizeof(int));
    memset(slipped, 0, (size_t)n * sizeof(int));
    for (int i = 0; i < n; ++i) left[i] = left_stop && left_stop[i];
    if (applied_torque(fi, t, fi->q, tau)) return -1;
    for (int i = 0; i < n; ++i) {
        if (fi->qd[i] != 0.0) {
            change |= fi->stuck[i] || fi->at_limit[i];
            fi->stuck[i] = 0;
            fi->at_limit[i] = 0;
            fi->dir[i] = fi->qd[i] > 0.0 ? 1.0 : -1.0;
        } else if (!stick) {
            fi->stuck[i] = 0;
        }
    }
    for (int iter = 0; iter < 4 * n + 4; ++iter) {
        if (manip_constrained_solve(m, fi->q, fi->qd, tau, fi->friction_model, fi->stuck, fi->at_limit, fi->dir, qdd,
                                    tau_f, tau_limit)) {
            fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "mode selection failed: %s", manip_error(m));
            return -1;
        }
        int landed = 0;
        for (int i = 0; i < n; ++i) {
            if (fi->stuck[i] || fi->at_limit[i] || fi->qd[i] != 0.0 || left[i] || slipped[i]) continue;
            const int side = touching(&m->joint[i], fi->q[i], qdd[i]);
            if (side && side * qdd[i] > 0.0) {
                fi->at_limit[i] = side;
                landed = change = 1;
                fmu_log(fi, FMU_OK, LOG_EVENTS, "t = %.9g: joint %d rests on its %s stop", t, i + 1, side_name(side));
            }
        }
        if (landed) continue;
        int worst = -1;
        double excess = 0.0;
        for (int i = 0; i < n; ++i) {
            const double e = fi->stuck[i] ? fabs(tau_f[i]) - m->joint[i].friction.static_
                                          : (fi->at_limit[i] ? fi->at_limit[i] * tau_limit[i] : 0.0);
            if (e > excess) { excess = e; worst = i; }
        }
        if (worst < 0) { settled = 1; break; }
        change = 1;
        if (fi->stuck[worst]) {
            const double d = tau_f[worst] > 0.0 ? 1.0 : -1.0;
            const int side = touching(&m->joint[worst], fi->q[worst], d);
            fi->stuck[worst] = 0;
            if (side == (int)d) {
                fi->at_limit[worst] = side; /* slips into its stop: rests on it */
            } else {
                fi->dir[worst] = d;
                slipped[worst] = 1;
                ++count;
            }
        } else {
            fmu_log(fi, FMU_OK, LOG_EVENTS, "t = %.12g: joint %d leaves its %s stop (tau_limit = %g)", t, worst + 1,
                    side_name(fi->at_limit[worst]), tau_limit[worst]);
            fi->dir[worst] = -fi->at_limit[worst]; /* off the stop */
            left[worst] = 1;
            fi->at_limit[worst] = 0;
            ++fi->limit_events;
            if (stick) fi->stuck[worst] = 1; /* candidate: kept if friction holds it */
        }
    }
    if (!settled) {
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "t = %.9g: no consistent friction and stop mode in %d solves", t,
                4 * n + 4);
        return -1;
    }
    for (int i = 0; i < n; ++i)
        if (fi->stuck[i] || fi->at_limit[i]) fi->starting[i] = 0;
        else if ((was_stuck[i] || slipped[i] || left[i]) && fi->qd[i] == 0.0) fi->starting[i] = 1;
    if (released) *released = count;
    if (changed) *changed = change;
    return 0;
}

/* The velocity below which a joint rebounding from a stop comes to rest on it (see impact). */
static double rest_velocity(const fmu_instance *fi) { return start_velocity(fi); }

/* The impact of the joints in hit[] (-1/+1: moving into that stop) on their stops: qd jumps by M^-1 p
 * (core: manip_limit_impact) with every joint in contact, resting ones included. A joint that rebounds
 * slower than the integration resolves comes to rest (Zeno): below rest_velocity, or where the bounce it
 * starts would rise less than the integration resolves of q there against the acceleration that pushes it
 * back, qd^2 < 2 a h_min with h_min = 10 (rtol |q| + atol); so does a joint in contact that the impulses set
 * moving off its stop that slowly. hit may be all 0: joints that touch their bound (no velocity into it).
 * Joints in left (may be NULL) left their stop at this event and take no part. Joints the impulses set moving leave their friction mode. */
static int impact(fmu_instance *fi, double t, const int *hit, const int *left)
{
    const int n = fi->n;
    manip_model *m = fi->model;
    int contact[MANIP_MAX_DOF] = {0}, rest[MANIP_MAX_DOF] = {0};
    double e[MANIP_MAX_DOF] = {0}, qd_minus[MANIP_MAX_DOF];
    double *tau = fi->scratch, *tau_f = fi->scratch + 2 * n, *qdd = fi->scratch + 3 * n;
    memcpy(qd_minus, fi->qd, (size_t)n * sizeof(double));
    for (int i = 0; i < n; ++i) {
        /* on a bound: hitting it, resting on it, or moving off it (the others' impulses may push it back on) */
        contact[i] = fi->at_limit[i] ? fi->at_limit[i]
                     : hit[i]        ? hit[i]
                     : left && left[i] ? 0 /* it left its stop at this event: the reaction pulls it off */
                                       : touching(&m->joint[i], fi->q[i], fi->qd[i]);
        e[i] = hit[i] ? m->joint[i].restitution : 0.0;
        if (e[i] * fabs(qd_minus[i]) < rest_velocity(fi)) e[i] = 0.0;
    }
    const double atol = fi->tolerance * FMU_ATOL_SCALE;
    for (int pass = 0; pass < 2; ++pass) {
        if (manip_limit_impact(m, fi->q, qd_minus, contact, e, fi->qd, NULL)) return -1;
        /* in contact and not moving away (to within the solve's rounding): at rest on the stop */
        for (int i = 0; i < n; ++i) rest[i] = contact[i] && contact[i] * fi->qd[i] >= 0.0 ? contact[i] : 0;
        if (pass) break;
        /* the acceleration back onto the stop of each rebounding joint, the resting ones held */
        if (applied_torque(fi, t, fi->q, tau) ||
            manip_constrained_solve(m, fi->q, fi->qd, tau, fi->friction_model, NULL, rest, fi->dir, qdd, tau_f, NULL))
            return -1;
        int zeno = 0;
        for (int i = 0; i < n; ++i) {
            if (!contact[i] || rest[i] || (hit[i] && e[i] == 0.0)) continue;
            /* a joint moving off its stop (rebounding, or set moving by the others' impulses) that the acceleration
             * pushes back on before it rises further than the integration resolves of q there, 10 (rtol |q| + atol):
             * at rest on the stop instead */
            const double a = contact[i] * qdd[i], height = 10.0 * (fi->tolerance * fabs(fi->q[i]) + atol);
            if (a > 0.0 && fi->qd[i] * fi->qd[i] < 2.0 * a * height) {
                e[i] = 0.0;
                if (!hit[i]) qd_minus[i] = 0.0; /* below the resolution: as if it had not moved */
                zeno = 1;
            }
        }
        if (!zeno) break;
    }
    for (int i = 0; i < n; ++i) {
        if (contact[i]) {
            if (fi->at_limit[i] && !rest[i]) {
                ++fi->limit_events; /* an impulse set a resting joint moving off its stop */
                fmu_log(fi, FMU_OK, LOG_EVENTS, "t = %.12g: joint %d leaves its %s stop at the impact", t, i + 1,
                        side_name(fi->at_limit[i]));
            }
            fi->at_limit[i] = rest[i];
            if (rest[i]) { fi->qd[i] = 0.0; fi->stuck[i] = 0; fi->starting[i] = 0; }
        }
        if (hit[i]) {
            ++fi->limit_events;
            fmu_log(fi, FMU_OK, LOG_EVENTS, "t = %.12g: joint %d hits its %s stop at qd = %.12g: %s %.12g", t, i + 1,
                    side_name(hit[i]), qd_minus[i], rest[i] ? "rests on it, e =" : "rebounds at",
                    rest[i] ? e[i] : fi->qd[i]);
        }
        if (fi->at_limit[i] || fi->qd[i] == qd_minus[i]) continue;
        /* the impulses changed this joint's velocity: a stuck joint slips (friction has no impulse), a sliding
         * one follows its new direction, one brought to rest may stick */
        const double d = fi->qd[i] > 0.0 ? 1.0 : -1.0;
        if (fi->qd[i] == 0.0) {
            fi->stuck[i] = fi->friction_model == FMU_FRICTION_STICK_SLIP;
        } else {
            if (fi->stuck[i]) ++fi->friction_events;
            fi->stuck[i] = 0;
            fi->starting[i] = 0;
            fi->dir[i] = d;
        }
    }
    return 0;
}

int fmu_initial_modes(fmu_instance *fi)
{
    const int n = fi->n;
    int hit[MANIP_MAX_DOF], hits = 0;
    for (int i = 0; i < n; ++i) {
        fi->at_limit[i] = 0;
        fi->stuck[i] = fi->friction_model == FMU_FRICTION_STICK_SLIP && fi->qd[i] == 0.0;
        const int side = touching(&fi->model->joint[i], fi->q[i], fi->qd[i]);
        hit[i] = side * fi->qd[i] > 0.0 ? side : 0; /* starts on a bound moving outward: an impact at the start */
        hits += hit[i] != 0;
    }
    if (hits && impact(fi, fi->time, hit, NULL)) return -1;
    return select_modes(fi, fi->time, NULL, NULL, NULL);
}

/* A root: a sliding joint stopped, a stuck joint reached its static limit, a free joint reached a stop, or
 * a joint on a stop has a reaction that crossed 0. */
static int handle_roots(fmu_instance *fi, double t)
{
    struct fmu_integrator *cv = fi->cv;
    const int n = fi->n;
    double *x = N_VGetArrayPointer(cv->y);
    memcpy(fi->q, x, (size_t)n * sizeof(double));
    memcpy(fi->qd, x + n, (size_t)n * sizeof(double));
    CVodeGetRootInfo(cv->mem, cv->rootsfound);
    double *tau = fi->scratch, *tau_f = fi->scratch + 2 * n, *qdd = fi->scratch + 3 * n;
    if (applied_torque(fi, t, fi->q, tau) ||
        manip_constrained_solve(fi->model, fi->q, fi->qd, tau, fi->friction_model, fi->stuck, fi->at_limit, fi->dir,
                                qdd, tau_f, NULL))
        return -1;
    int stopped = 0, hit[MANIP_MAX_DOF], left[MANIP_MAX_DOF], hits = 0;
    memset(hit, 0, (size_t)n * sizeof(int));
    memset(left, 0, (size_t)n * sizeof(int));
    for (int i = 0; i < cv->nfric; ++i) {
        if (!cv->rootsfound[i] || fi->at_limit[i]) continue;
        ++fi->friction_events;
        if (fi->stuck[i]) {
            fi->stuck[i] = 0;
            fi->starting[i] = 1; /* breaks away from rest */
            fi->dir[i] = tau_f[i] > 0.0 ? 1.0 : -1.0;
            fmu_log(fi, FMU_OK, LOG_EVENTS, "t = %.9g: joint %d slips (|tau_friction| = %g reached static %g)", t,
                    i + 1, fabs(tau_f[i]), fi->model->joint[i].friction.static_);
        } else {
            fi->qd[i] = 0.0; /* exactly at rest */
            fi->stuck[i] = 1; /* candidate: kept if it can hold */
            stopped = 1;
            fmu_log(fi, FMU_OK, LOG_EVENTS, "t = %.9g: joint %d stops (qd crossed 0)", t, i + 1);
        }
    }
    for (int k = 0; k < cv->nlim; ++k) {
        if (!cv->rootsfound[cv->nfric + k]) continue;
        const int i = cv->lim_index[k];
        const manip_joint *J = &fi->model->joint[i];
        if (fi->at_limit[i]) { /* the reaction crossed 0: the joint leaves its stop from rest */
            fmu_log(fi, FMU_OK, LOG_EVENTS, "t = %.12g: joint %d leaves its %s stop", t, i + 1,
                    side_name(fi->at_limit[i]));
            fi->dir[i] = -fi->at_limit[i]; /* off the stop: its indicator starts with an offset (see roots) */
            fi->at_limit[i] = 0;
            left[i] = 1;
            ++fi->limit_events;
            if (fi->friction_model == FMU_FRICTION_STICK_SLIP) fi->stuck[i] = 1; /* candidate */
            continue;
        }
        const int side = fabs(fi->q[i] - J->upper) <= fabs(fi->q[i] - J->lower) ? 1 : -1;
        fi->q[i] = side > 0 ? J->upper : J->lower; /* exactly on the bound (the root is found to within ttol) */
    }
    /* every free joint on a bound moving outward hits; one that touched its bound moving off it (its acceleration
     * turned it back within the root's tolerance) is in contact too, and may come to rest (see impact) */
    int touched = 0;
    for (int i = 0; i < n; ++i) {
        if (fi->at_limit[i] || fi->stuck[i] || left[i]) continue;
        const int side = touching(&fi->model->joint[i], fi->q[i], fi->qd[i]);
        if (side * fi->qd[i] > 0.0) { hit[i] = side; ++hits; }
        else touched |= side != 0;
    }
    if ((hits || touched) && impact(fi, t, hit, left)) return -1;
    int released = 0;
    if (select_modes(fi, t, left, &released, NULL)) return -1;
    if (stopped && released)
        fmu_log(fi, FMU_OK, LOG_EVENTS, "t = %.9g: %d joint(s) at rest cannot hold and slide on", t, released);
    memcpy(x, fi->q, (size_t)n * sizeof(double));
    memcpy(x + n, fi->qd, (size_t)n * sizeof(double));
    return 0;
}

/* Inputs change at communication points: a stuck joint whose reaction now exceeds its static limit breaks
 * away here, a joint on a stop leaves it, a joint at rest on a bound is pushed onto its stop (the indicator
 * jumped, CVODE sees no crossing). */
static int check_modes_at_step_start(fmu_instance *fi)
{
    int check = count_locked(fi);
    for (int i = 0; i < fi->n && !check; ++i)
        check = fi->qd[i] == 0.0 && touching(&fi->model->joint[i], fi->q[i], 0.0);
    if (!check) return 0;
    int released = 0, changed = 0;
    if (select_modes(fi, fi->time, NULL, &released, &changed)) return -1;
    if (released) {
        fi->friction_events += released;
        fmu_log(fi, FMU_OK, LOG_EVENTS, "t = %.9g: %d stuck joint(s) slip as the inputs change", fi->time, released);
    }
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

/* dqdd = M_FF(q)^-1 dtau_F on the free joints, 0 on the stuck ones: the change of qdd when the
 * applied torque changes by dtau at the same state (tau = M qdd + V + G + tau_f, and neither V, G nor a
 * sliding joint's friction depends on tau; a stuck joint has qdd = 0, and the free ones see M_FF).
 * M_FF is factored again when the mode changed or q moved more than FMU_RESPONSE_DQ from where it was:
 * it is used for a correction, to about that relative accuracy. */
static int torque_response(fmu_instance *fi, const double *q, const double *dtau, double *dqdd)
{
    struct fmu_integrator *cv = fi->cv;
    const int n = fi->n;
    int fresh = cv->resp_valid;
    for (int i = 0; i < n && fresh; ++i)
        if ((fi->stuck[i] || fi->at_limit[i]) != cv->stuck_resp[i] || fabs(q[i] - cv->q_resp[i]) > FMU_RESPONSE_DQ)
            fresh = 0;
    if (!fresh) {
        cv->resp_valid = 0;
        if (manip_mass_matrix(fi->model, q, cv->M)) return -1;
        int nf = 0;
        for (int i = 0; i < n; ++i)
            if (!fi->stuck[i] && !fi->at_limit[i]) cv->free_index[nf++] = i;
        for (int a = 0; a < nf; ++a)
            for (int b = 0; b < nf; ++b) cv->L_resp[a * nf + b] = cv->M[cv->free_index[a] * n + cv->free_index[b]];
        if (chol_factor(cv->L_resp, nf, nf)) return -1;
        cv->nfree = nf;
        memcpy(cv->q_resp, q, (size_t)n * sizeof(double));
        for (int i = 0; i < n; ++i) cv->stuck_resp[i] = fi->stuck[i] || fi->at_limit[i];
        cv->resp_valid = 1;
    }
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
    input_values(fi, 0.0, du, du + fi->n);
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
    return wrench ? add_wrench_torque(fi, q, du + n, dtau) : 0;
}

/* Held inputs jump at a communication point, and qdd jumps with them. CVODE's Nordsieck history
 * z_j = h^j x^(j)(t_n) / j! still holds the old x' = (qd, qdd): the next step's predictor is off by
 * about h |dqdd|, so its error test fails or cuts the step, at every communication point. A restart
 * would drop to order 1. Instead the history takes the new first derivative, z_1 += h (0, dqdd) with
 * dqdd = M_FF^-1 dtau: what stays inconsistent (z_2 and up, O(h^2 |dqdd|), and M_FF's error) the error
 * test still measures. CVodeGetNonlinearSystemData hands out z_0 and z_1 themselves. */
static void absorb_input_jump(fmu_instance *fi)
{
    struct fmu_integrator *cv = fi->cv;
    const int n = fi->n;
    double du[MANIP_MAX_DOF + 6];
    if (!input_jump(fi, du)) return;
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
    double dtau[MANIP_MAX_DOF], dqdd[MANIP_MAX_DOF];
    if (torque_jump(fi, q, du, dtau) || torque_response(fi, q, dtau, dqdd))
        return; /* could not evaluate: CVODE's own step control copes */
    double *z = N_VGetArrayPointer(z1);
    for (int i = 0; i < n; ++i) z[n + i] += h * dqdd[i];
    ++cv->jumps;
}

fmu_status fmu_integrate(fmu_instance *fi, double t_end, double *last_time)
{
    struct fmu_integrator *cv = fi->cv;
    const int n = fi->n;
    double *x = N_VGetArrayPointer(cv->y);
    int flag, events = 0, retried = 0;
    const int events0 = fi->friction_events;
    if (cv->nroots) save_step_start(fi);
retry:
    if (cv->nroots && check_modes_at_step_start(fi)) return FMU_ERROR;
    if (cv->restart || cv->t != fi->time) {
        memcpy(x, fi->q, (size_t)n * sizeof(double));
        memcpy(x + n, fi->qd, (size_t)n * sizeof(double));
        if (reinit(fi, fi->time)) return FMU_ERROR;
        cv->restart = 0;
    }
    else
        absorb_input_jump(fi);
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
    /* stuck joints are exactly at rest: their state derivative is exactly zero */
    const double v_start = start_velocity(fi);
    const double q_start = start_distance(fi);
    for (int i = 0; i < n; ++i) /* under way, and off any stop: the indicators drop their offsets, keeping their signs */
        if (fi->starting[i] && fi->dir[i] * fi->qd[i] > v_start &&
            (!(isfinite(fi->model->joint[i].lower) || isfinite(fi->model->joint[i].upper)) ||
             stop_distance(&fi->model->joint[i], fi->q[i]) > q_start))
            fi->starting[i] = 0;
    input_values(fi, t_end - fi->time, cv->u_end, cv->u_end + n); /* for input_jump */
    fi->time = t_end;
    cv->t = t_end;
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
}
