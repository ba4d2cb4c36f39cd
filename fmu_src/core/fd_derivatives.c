/*
 * fd_derivatives.c: the partial derivatives of forward dynamics with friction, locked joints and a tool
 * wrench, from those of inverse dynamics (rnea_derivatives.c), as Carpentier & Mansard (RSS 2018, sec. V)
 * and Pinocchio's computeABADerivatives obtain them:
 *   ID(q, qd, qdd) = RNEA(q, qd, qdd) + tau_f(qd) - tau - J(q)^T w = 0 on the free joints F,  qdd_S = 0,
 *   M_FF dqdd_F/dx = -(d ID / dx)_F,   x = q, qd, tau, w,
 * with d ID/dtau = -I, d ID/dw = -J^T and d ID/dqd = d RNEA/dqd + diag(tau_f'(qd)) (friction.c's slopes).
 * A locked joint (stuck by friction, or on a stop) has qdd_i = 0 whatever the state: its row is 0.
 */
#include "linalg.h"
#include "model_internal.h"

/* Joint torques of a wrench [f; n] fixed in the base frame at the tool point p: for a revolute joint i with
 * axis z_i through o_i, tau_i = z_i . ((p - o_i) x f + n); for a prismatic one tau_i = z_i . f. Joint j
 * turns (revolute: about z_j through o_j) or shifts (prismatic: along z_j) everything after it:
 *   j <= i: d z_i = z_j x z_i, d (p - o_i) = z_j x (p - o_i) (revolute j; 0 for a prismatic one),
 *   j > i:  z_i and o_i are fixed, d p = z_j x (p - o_j) (revolute j) or z_j (prismatic j). */
int manip_wrench_torque_derivative(manip_model *m, const double *q, const double *w, double *dq)
{
    int rc = manip_check_ready(m, q, m->n, "q");
    if (!rc) rc = manip_check_ready(m, w, 6, "wrench");
    if (rc) return rc;
    const int n = m->n;
    double *Rw = work_K(m), *pw = Rw + 9 * n;
    manip_body_poses(m, q, Rw, pw);
    double p[3], R_T[9];
    tf_compose(R_T, p, Rw + 9 * (n - 1), pw + 3 * (n - 1), m->Rtool, m->ptool);
    const double *f = w, *mo = w + 3;
    for (int i = 0; i < n; ++i) {
        const double zi[3] = {Rw[9 * i + 2], Rw[9 * i + 5], Rw[9 * i + 8]}, *oi = pw + 3 * i;
        const int rev_i = m->body[i].type == MANIP_REVOLUTE;
        double r[3], rf[3], moment[3];
        v3_sub(r, p, oi);
        v3_cross(rf, r, f);
        v3_add(moment, rf, mo);
        for (int j = 0; j < n; ++j) {
            const double zj[3] = {Rw[9 * j + 2], Rw[9 * j + 5], Rw[9 * j + 8]}, *oj = pw + 3 * j;
            const int rev_j = m->body[j].type == MANIP_REVOLUTE;
            double d = 0.0, dz[3], dr[3], t[3];
            if (j <= i) {
                if (rev_j) {
                    v3_cross(dz, zj, zi);
                    if (rev_i) {
                        v3_cross(dr, zj, r);
                        v3_cross(t, dr, f);
                        d = v3_dot(dz, moment) + v3_dot(zi, t);
                    } else {
                        d = v3_dot(dz, f);
                    }
                }
            } else if (rev_i) {
                if (rev_j) {
                    double rj[3];
                    v3_sub(rj, p, oj);
                    v3_cross(dr, zj, rj);
                } else {
                    v3_copy(dr, zj);
                }
                v3_cross(t, dr, f);
                d = v3_dot(zi, t);
            }
            dq[(size_t)i * n + j] = d;
        }
    }
    return MANIP_OK;
}

/* Columns of X (n x cols, row-major, leading dimension ld) replaced on the free rows by M_FF^-1 (sign X_F),
 * and set to 0 on the locked rows. */
static void solve_free(const double *L, const int *F, int nf, int n, double sign, double *X, int cols, int ld)
{
    double x[MANIP_MAX_DOF];
    for (int c = 0; c < cols; ++c) {
        for (int a = 0; a < nf; ++a) x[a] = sign * X[(size_t)F[a] * ld + c];
        chol_solve(L, nf, nf, x);
        for (int i = 0; i < n; ++i) X[(size_t)i * ld + c] = 0.0;
        for (int a = 0; a < nf; ++a) X[(size_t)F[a] * ld + c] = x[a];
    }
}

int manip_fd_derivatives(manip_model *m, const double *q, const double *qd, const double *tau, const double *w,
                         int friction_kind, const int *stuck, const int *at_limit, const double *dir, double *qdd,
                         double *dqdd_dq, double *dqdd_dqd, double *dqdd_dtau, double *dqdd_dw)
{
    int rc = manip_check_ready(m, q, m->n, "q");
    if (!rc) rc = manip_check_ready(m, qd, m->n, "qd");
    if (!rc) rc = manip_check_ready(m, tau, m->n, "tau");
    if (!rc && w) rc = manip_check_ready(m, w, 6, "wrench");
    if (rc) return rc;
    const int n = m->n;
    int has_w = 0;
    for (int k = 0; w && k < 6; ++k) has_w |= w[k] != 0.0;
    double J[6 * MANIP_MAX_DOF], tau_app[MANIP_MAX_DOF], tau_f[MANIP_MAX_DOF];
    if ((has_w || dqdd_dw) && (rc = manip_jacobian(m, q, 0, J))) return rc;
    for (int i = 0; i < n; ++i) {
        tau_app[i] = tau[i];
        if (has_w)
            for (int r = 0; r < 6; ++r) tau_app[i] += J[r * n + i] * w[r];
    }
    if ((rc = manip_constrained_solve(m, q, qd, tau_app, friction_kind, stuck, at_limit, dir, qdd, tau_f, NULL)))
        return rc;
    if (!dqdd_dq && !dqdd_dqd && !dqdd_dtau && !dqdd_dw) return MANIP_OK;

    int F[MANIP_MAX_DOF], nf = 0;
    for (int i = 0; i < n; ++i)
        if (!((stuck && stuck[i]) || (at_limit && at_limit[i]))) F[nf++] = i;
    if ((dqdd_dq || dqdd_dqd) && (rc = manip_rnea_derivatives(m, q, qd, qdd, dqdd_dq, dqdd_dqd))) return rc;
    double *M = work_S(m), *L = M + (size_t)n * n; /* after the solve, which used work_S */
    if (dqdd_dq && has_w) { /* d ID/dq = d RNEA/dq - d(J^T w)/dq */
        if ((rc = manip_wrench_torque_derivative(m, q, w, L))) return rc;
        for (size_t k = 0; k < (size_t)n * n; ++k) dqdd_dq[k] -= L[k];
    }
    if (dqdd_dqd)
        for (int a = 0; a < nf; ++a) {
            const int i = F[a];
            dqdd_dqd[(size_t)i * n + i] += manip_friction_slope(&m->joint[i].friction, friction_kind, qd[i],
                                                                dir ? dir[i] : 0.0);
        }
    if ((rc = manip_mass_matrix(m, q, M))) return rc;
    for (int a = 0; a < nf; ++a)
        for (int b = 0; b < nf; ++b) L[a * nf + b] = M[(size_t)F[a] * n + F[b]];
    if (nf && chol_factor(L, nf, nf))
        return manip_fail(m, MANIP_ESINGULAR, "fd derivatives: the free joints' mass matrix is not positive definite");
    if (dqdd_dq) solve_free(L, F, nf, n, -1.0, dqdd_dq, n, n);
    if (dqdd_dqd) solve_free(L, F, nf, n, -1.0, dqdd_dqd, n, n);
    if (dqdd_dtau) { /* d ID/dtau = -I: columns of the identity, a locked joint's torque moves only its reaction */
        for (int i = 0; i < n; ++i)
            for (int j = 0; j < n; ++j) dqdd_dtau[(size_t)i * n + j] = i == j; /* locked rows: not read */
        solve_free(L, F, nf, n, 1.0, dqdd_dtau, n, n);
    }
    if (dqdd_dw) { /* d ID/dw = -J^T */
        for (int i = 0; i < n; ++i)
            for (int r = 0; r < 6; ++r) dqdd_dw[(size_t)i * 6 + r] = J[r * n + i];
        solve_free(L, F, nf, n, 1.0, dqdd_dw, 6, 6);
    }
    return MANIP_OK;
}
