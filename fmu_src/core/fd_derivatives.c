/*
 * fd_derivatives.c: the partial derivatives of forward dynamics with friction, locked joints and a tool
 * wrench, from those of inverse dynamics (rnea_derivatives.c), as Carpentier & Mansard (RSS 2018, sec. V)
 * and Pinocchio's computeABADerivatives obtain them:
 *   ID(q, qd, qdd) = RNEA(q, qd, qdd) + tau_f(qd) - tau - J(q)^T w = 0 on the free joints F,  qdd_S = 0,
 *   M_FF dqdd_F/dx = -(d ID / dx)_F,   x = q, qd, tau, w,
 * with d ID/dtau = -I, d ID/dw = -J^T and d ID/dqd = d RNEA/dqd + diag(tau_f'(qd)) (friction.c's slopes).
 * A locked joint (stuck by friction, or on a stop) has qdd_i = 0 whatever the state: its row is 0.
 * qdd, M and h = V + G come from rnea_derivatives.c's own outward pass (its stages), and M_FF's Cholesky factor
 * serves qdd and every right-hand side.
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

/* The right-hand sides -(d ID/dx)_F of M_FF dqdd_F/dx = -(d ID/dx)_F side by side: a block of the packed
 * nf x cols matrix B (row-major, free rows only) from column c0, sign X_F for an n x w block X (leading
 * dimension ld); after the solve, back into X with 0 on the locked rows. */
static void pack_rows(const double *X, int w, int ld, double sign, const int *F, int nf, double *B, int cols, int c0)
{
    for (int a = 0; a < nf; ++a)
        for (int c = 0; c < w; ++c) B[(size_t)a * cols + c0 + c] = sign * X[(size_t)F[a] * ld + c];
}

static void unpack_rows(const double *B, int cols, int c0, const int *F, int nf, int n, double *X, int w, int ld)
{
    for (int i = 0; i < n; ++i)
        for (int c = 0; c < w; ++c) X[(size_t)i * ld + c] = 0.0;
    for (int a = 0; a < nf; ++a)
        for (int c = 0; c < w; ++c) X[(size_t)F[a] * ld + c] = B[(size_t)a * cols + c0 + c];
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
    double J[6 * MANIP_MAX_DOF], tau_app[MANIP_MAX_DOF];
    if ((has_w || dqdd_dw) && (rc = manip_jacobian(m, q, 0, J))) return rc;
    for (int i = 0; i < n; ++i) {
        tau_app[i] = tau[i];
        if (has_w)
            for (int r = 0; r < 6; ++r) tau_app[i] += J[r * n + i] * w[r];
    }
    /* qdd from M_FF qdd_F = tau_F - tau_f,F(qd) - h_F(q, qd), qdd_S = 0 (what manip_constrained_solve's locked
     * ABA gives), with M and h from the derivatives' own outward pass at qdd = 0 (rnea_derivatives.c), and the
     * Cholesky factor of M_FF, which the derivatives below need anyway */
    int F[MANIP_MAX_DOF], nf = 0;
    for (int i = 0; i < n; ++i)
        if (!((stuck && stuck[i]) || (at_limit && at_limit[i]))) F[nf++] = i;
    double *M = work_S(m), *L = M + (size_t)n * n, *B = L + (size_t)n * n, h[MANIP_MAX_DOF], b_F[MANIP_MAX_DOF];
    manip_rnea_derivatives_outward(m, q, qd, NULL);
    manip_rnea_derivatives_mass_bias(m, M, h);
    for (int a = 0; a < nf; ++a)
        for (int b = 0; b < nf; ++b) L[a * nf + b] = M[(size_t)F[a] * n + F[b]];
    if (nf && chol_factor(L, nf, nf))
        return manip_fail(m, MANIP_ESINGULAR, "fd derivatives: the free joints' mass matrix is not positive definite");
    for (int a = 0; a < nf; ++a) {
        const int i = F[a];
        b_F[a] = tau_app[i] - h[i] - manip_free_friction(&m->joint[i].friction, friction_kind, qd[i], dir ? dir[i] : 0.0);
    }
    chol_solve(L, nf, nf, b_F);
    for (int i = 0; i < n; ++i) qdd[i] = 0.0;
    for (int a = 0; a < nf; ++a) qdd[F[a]] = b_F[a];
    if (!dqdd_dq && !dqdd_dqd && !dqdd_dtau && !dqdd_dw) return MANIP_OK;

    if (dqdd_dq || dqdd_dqd) {
        manip_rnea_derivatives_accelerate(m, qdd);
        manip_rnea_derivatives_inward(m, dqdd_dq, dqdd_dqd);
    }
    if (dqdd_dq && has_w) { /* d ID/dq = d RNEA/dq - d(J^T w)/dq (B as scratch before the solve) */
        if ((rc = manip_wrench_torque_derivative(m, q, w, B))) return rc;
        for (size_t k = 0; k < (size_t)n * n; ++k) dqdd_dq[k] -= B[k];
    }
    if (dqdd_dqd)
        for (int a = 0; a < nf; ++a) {
            const int i = F[a];
            dqdd_dqd[(size_t)i * n + i] += manip_friction_slope(&m->joint[i].friction, friction_kind, qd[i],
                                                                dir ? dir[i] : 0.0);
        }
    /* every right-hand side in one n_F x cols block, solved by rows (chol_solve_rows):
     * [-dID/dq | -dID/dqd | I (d ID/dtau = -I) | J^T (d ID/dw = -J^T)] on the free rows */
    double T[MANIP_MAX_DOF * 6];
    const int c_dq = 0, c_dqd = c_dq + (dqdd_dq ? n : 0), c_dtau = c_dqd + (dqdd_dqd ? n : 0);
    const int c_dw = c_dtau + (dqdd_dtau ? n : 0), cols = c_dw + (dqdd_dw ? 6 : 0);
    if (dqdd_dq) pack_rows(dqdd_dq, n, n, -1.0, F, nf, B, cols, c_dq);
    if (dqdd_dqd) pack_rows(dqdd_dqd, n, n, -1.0, F, nf, B, cols, c_dqd);
    if (dqdd_dtau) /* a locked joint's torque moves only its reaction: the identity's free rows */
        for (int a = 0; a < nf; ++a)
            for (int j = 0; j < n; ++j) B[(size_t)a * cols + c_dtau + j] = F[a] == j;
    if (dqdd_dw) {
        for (int i = 0; i < n; ++i)
            for (int r = 0; r < 6; ++r) T[i * 6 + r] = J[r * n + i];
        pack_rows(T, 6, 6, 1.0, F, nf, B, cols, c_dw);
    }
    chol_solve_rows(L, nf, nf, B, cols, cols);
    if (dqdd_dq) unpack_rows(B, cols, c_dq, F, nf, n, dqdd_dq, n, n);
    if (dqdd_dqd) unpack_rows(B, cols, c_dqd, F, nf, n, dqdd_dqd, n, n);
    if (dqdd_dtau) unpack_rows(B, cols, c_dtau, F, nf, n, dqdd_dtau, n, n);
    if (dqdd_dw) unpack_rows(B, cols, c_dw, F, nf, n, dqdd_dw, 6, 6);
    return MANIP_OK;
}
