/*
 * derivatives.c: FMI directional and adjoint derivatives, analytic, at the current point and mode.
 *
 * Knowns: the inputs u = (tau, f_ext, n_ext), and in Model Exchange the states x = (q, qd). Unknowns: the
 * state derivatives (qd = der(q), qdd = der(qd)) and the Real outputs:
 *   q, qd              the states themselves
 *   qdd                dqdd/d(q, qd, tau, w) (core: fd_derivatives.c), 0 in a locked joint's row
 *   tau_friction       a sliding joint's law: its slope in qd; a stuck joint's reaction r_i
 *   tau_limit          a joint on a stop: its reaction r_i (0 elsewhere)
 *                      r = tau_app - RNEA(q, qd, qdd), tau_app = clip(tau) + J^T w, so
 *                      dr = d(J^T w) - dRNEA|_qdd - M dqdd (dtau_app/dtau = 0 for a clipped actuator)
 *   p_tool, quat_tool  J_v dq, and quat' = 1/2 (0, omega) (x) quat with omega = J_w dq (base frame)
 *   kinetic_energy     dK/dqd = (M qd)^T, dK/dq_j = 1/2 qd^T (dM/dq_j) qd = 1/2 qd^T d(M a)/dq_j at a = qd
 *   potential_energy   dU/dq = G^T
 * sensitivity = J seed (directional) or J^T seed (adjoint, FMI 3) over the requested rows and columns.
 */
#include "instance.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

enum { K_Q, K_QD, K_TAU, K_W }; /* the knowns' blocks: column = block offset + index */

typedef struct {
    int n, nk;               /* nk = 3 n + 6 columns: q, qd, tau, w */
    double *qdd_d;           /* dqdd/d(all knowns): n x nk */
    double *react;           /* dr/d(all knowns): n x nk */
    double *J;               /* the tool Jacobian 6 x n */
    double *dK;              /* dK/d(q, qd): 2 n */
    double *G;               /* dU/dq: n */
    double quat[4];
} jacobians;

static void free_jacobians(jacobians *jc)
{
    free(jc->qdd_d); free(jc->react); free(jc->J); free(jc->dK); free(jc->G);
}

static int column_of(const fmu_instance *fi, const fmu_var *x)
{
    const int n = fi->n;
    if (!x || x->type != VT_REAL) return -1;
    const double *p = x->real;
    if (p >= fi->q && p < fi->q + n) return fi->model_exchange ? (int)(p - fi->q) : -2;
    if (p >= fi->qd && p < fi->qd + n) return fi->model_exchange ? n + (int)(p - fi->qd) : -2;
    if (p >= fi->tau && p < fi->tau + n) return 2 * n + (int)(p - fi->tau);
    if (p >= fi->f_ext && p < fi->f_ext + 3) return 3 * n + (int)(p - fi->f_ext);
    if (p >= fi->n_ext && p < fi->n_ext + 3) return 3 * n + 3 + (int)(p - fi->n_ext);
    return -1;
}

/* Every block at the current point (the file's comment). */
static int compute(fmu_instance *fi, jacobians *jc)
{
    const int n = fi->n, nk = 3 * n + 6;
    manip_model *m = fi->model;
    jc->n = n;
    jc->nk = nk;
    jc->qdd_d = calloc((size_t)n * nk, sizeof(double));
    jc->react = calloc((size_t)n * nk, sizeof(double));
    jc->J = calloc(6 * (size_t)n, sizeof(double));
    jc->dK = calloc(2 * (size_t)n, sizeof(double));
    jc->G = calloc((size_t)n, sizeof(double));
    double *work = calloc(8 * (size_t)n * n + 12 * (size_t)n, sizeof(double));
    int rc = !jc->qdd_d || !jc->react || !jc->J || !jc->dK || !jc->G || !work;
    if (rc) {
        free(work);
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "out of memory for the directional derivatives");
        return -1;
    }
    double *A = work, *B = A + n * n, *du = B + n * n, *Rq = du + n * n + 6 * n, *Rqd = Rq + n * n, *M = Rqd + n * n;
    double *D = M + n * n, *x = D + n * n, *qdd = x + 2 * n, *zero = qdd + n;
    memcpy(x, fi->q, (size_t)n * sizeof(double));
    memcpy(x + n, fi->qd, (size_t)n * sizeof(double));
    double w[6], tau[MANIP_MAX_DOF], p_tool[3];
    fmu_input_values(fi, 0.0, tau, w);
    rc = fmu_state_jacobian(fi, fi->time, x, A, B, qdd, du) || manip_rnea_derivatives(m, fi->q, fi->qd, qdd, Rq, Rqd) ||
         manip_mass_matrix(m, fi->q, M) || manip_jacobian(m, fi->q, 0, jc->J) ||
         manip_tool_pose(m, fi->q, p_tool, jc->quat) || manip_gravity(m, fi->q, jc->G);
    if (!rc && fmu_has_wrench(fi)) rc = manip_wrench_torque_derivative(m, fi->q, w, D);
    else if (!rc) memset(D, 0, (size_t)n * n * sizeof(double));
    if (rc) {
        free(work);
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "directional derivatives failed: %s", manip_error(m));
        return -1;
    }
    const double *Ct = du, *Dw = du + (size_t)n * n;
    for (int i = 0; i < n; ++i) {
        double *row = jc->qdd_d + (size_t)i * nk, *r = jc->react + (size_t)i * nk;
        for (int j = 0; j < n; ++j) {
            row[j] = A[i * n + j];
            row[n + j] = B[i * n + j];
            row[2 * n + j] = Ct[i * n + j];
        }
        for (int k = 0; k < 6; ++k) row[3 * n + k] = Dw[i * 6 + k];
        /* dr_i = d(J^T w)_i - dRNEA_i - (M dqdd)_i; dtau_app/dtau = I but for clipped actuators */
        for (int j = 0; j < n; ++j) {
            r[j] = D[i * n + j] - Rq[i * n + j];
            r[n + j] = -Rqd[i * n + j];
            r[2 * n + j] = i == j && !fmu_effort_clipped(fi, j);
        }
        for (int k = 0; k < 6; ++k) r[3 * n + k] = jc->J[k * n + i];
        for (int c = 0; c < nk; ++c) {
            double s = 0.0;
            for (int l = 0; l < n; ++l) s += M[i * n + l] * jc->qdd_d[(size_t)l * nk + c];
            r[c] -= s;
        }
    }
    /* dK/dq_j = 1/2 qd^T d(M a)/dq_j at a = qd: d RNEA(q, 0, qd)/dq - d RNEA(q, 0, 0)/dq = d(M a)/dq */
    for (int i = 0; i < n; ++i) zero[i] = 0.0;
    rc = manip_rnea_derivatives(m, fi->q, zero, fi->qd, Rq, NULL) || manip_rnea_derivatives(m, fi->q, zero, zero, Rqd, NULL);
    if (rc) {
        free(work);
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "directional derivatives failed: %s", manip_error(m));
        return -1;
    }
    for (int j = 0; j < n; ++j) {
        double s = 0.0, t = 0.0;
        for (int i = 0; i < n; ++i) {
            s += fi->qd[i] * (Rq[i * n + j] - Rqd[i * n + j]);
            t += M[j * n + i] * fi->qd[i];
        }
        jc->dK[j] = 0.5 * s;
        jc->dK[n + j] = t;
    }
    free(work);
    return 0;
}

/* d unknown / d known(column c), or NAN if the unknown is not one this FMU differentiates. */
static double entry(const fmu_instance *fi, const jacobians *jc, const fmu_var *x, int c)
{
    const int n = fi->n, nk = jc->nk;
    const double *p = x->real;
    if (p >= fi->q && p < fi->q + n) return c == (int)(p - fi->q) ? 1.0 : 0.0;
    if (p >= fi->qd && p < fi->qd + n) return c == n + (int)(p - fi->qd) ? 1.0 : 0.0;
    if (p >= fi->qdd && p < fi->qdd + n) return jc->qdd_d[(size_t)(p - fi->qdd) * nk + c];
    if (p >= fi->tau_f && p < fi->tau_f + n) {
        const int i = (int)(p - fi->tau_f);
        if (fi->at_limit[i]) return 0.0;
        if (fi->stuck[i]) return jc->react[(size_t)i * nk + c];
        return c == n + i ? manip_friction_slope(&fi->model->joint[i].friction, fi->friction_model, fi->qd[i],
                                                 fi->dir[i])
                          : 0.0;
    }
    if (p >= fi->tau_limit && p < fi->tau_limit + n) {
        const int i = (int)(p - fi->tau_limit);
        return fi->at_limit[i] ? jc->react[(size_t)i * nk + c] : 0.0;
    }
    if (p == &fi->kinetic_energy) return c < 2 * n ? jc->dK[c] : 0.0;
    if (p == &fi->potential_energy) return c < n ? jc->G[c] : 0.0;
    if (p >= fi->p_tool && p < fi->p_tool + 3) return c < n ? jc->J[(p - fi->p_tool) * n + c] : 0.0;
    if (p >= fi->quat_tool && p < fi->quat_tool + 4) {
        if (c >= n) return 0.0;
        const double *qt = jc->quat, om[3] = {jc->J[3 * n + c], jc->J[4 * n + c], jc->J[5 * n + c]};
        /* 1/2 (0, om) (x) (w, v) = 1/2 (-om . v, w om + om x v) */
        const int k = (int)(p - fi->quat_tool);
        if (k == 0) return -0.5 * (om[0] * qt[1] + om[1] * qt[2] + om[2] * qt[3]);
        const double cross[3] = {om[1] * qt[3] - om[2] * qt[2], om[2] * qt[1] - om[0] * qt[3],
                                 om[0] * qt[2] - om[1] * qt[1]};
        return 0.5 * (qt[0] * om[k - 1] + cross[k - 1]);
    }
    return NAN;
}

fmu_status fmu_directional_derivative(fmu_instance *fi, const unsigned *unknowns, size_t nu, const unsigned *knowns,
                                      size_t nk, const double *seed, double *sensitivity, int adjoint)
{
    const char *fn = adjoint ? "GetAdjointDerivative" : "GetDirectionalDerivative";
    if ((nu && (!unknowns || !sensitivity)) || (nk && !knowns) || (!seed && (adjoint ? nu : nk))) {
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "%s: NULL array", fn);
        return FMU_ERROR;
    }
    if (fi->controller) {
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "%s: the %s controller FMU provides no derivatives", fn,
                fmu_controller_name(fi->controller));
        return FMU_ERROR;
    }
    if (fi->state == ST_INITIALIZATION && !fi->model->finalized && manip_finalize(fi->model)) {
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "invalid parameter: %s", manip_error(fi->model));
        return FMU_ERROR;
    }
    int cols[2 * MANIP_MAX_DOF + MANIP_MAX_DOF + 6];
    if (nk > sizeof cols / sizeof cols[0]) {
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "%s: %llu knowns: this FMU has at most %llu", fn,
                (unsigned long long)nk, (unsigned long long)(sizeof cols / sizeof cols[0]));
        return FMU_ERROR;
    }
    for (size_t k = 0; k < nk; ++k) {
        const fmu_var *x = fmu_lookup(fi, knowns[k]);
        cols[k] = column_of(fi, x);
        if (cols[k] < 0) {
            fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "%s: known %u%s%s%s is not %s", fn, knowns[k], x ? " (" : "",
                    x ? x->name : "", x ? ")" : "",
                    cols[k] == -2 ? "a known in Co-Simulation, where the knowns are the inputs"
                                  : (fi->model_exchange ? "a continuous state or a Real input"
                                                        : "a Real input"));
            return FMU_ERROR;
        }
    }
    if (fmu_update_outputs(fi, 1u << G_DYNAMICS)) return FMU_ERROR;
    jacobians jc = {0};
    if (compute(fi, &jc)) { free_jacobians(&jc); return FMU_ERROR; }
    if (adjoint)
        for (size_t k = 0; k < nk; ++k) sensitivity[k] = 0.0;
    for (size_t u = 0; u < nu; ++u) {
        const fmu_var *x = fmu_lookup(fi, unknowns[u]);
        if (!x || x->type != VT_REAL || isnan(entry(fi, &jc, x, 0))) {
            fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "%s: unknown %u%s%s%s is not a state derivative or a Real output "
                    "this FMU differentiates", fn, unknowns[u], x ? " (" : "", x ? x->name : "", x ? ")" : "");
            free_jacobians(&jc);
            return FMU_ERROR;
        }
        double s = 0.0;
        for (size_t k = 0; k < nk; ++k) {
            const double d = entry(fi, &jc, x, cols[k]);
            if (adjoint) sensitivity[k] += d * seed[u];
            else s += d * seed[k];
        }
        if (!adjoint) sensitivity[u] = s;
    }
    free_jacobians(&jc);
    return FMU_OK;
}
