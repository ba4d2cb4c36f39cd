/*
 * cartesian.c: Cartesian-space dynamics F = Mx Xdd + Vx + Gx (lecture):
 *   Mx = J^-T M J^-1,   Vx = J^-T (V - M J^-1 Jdot qd),   Gx = J^-T G
 * for the n task rows of the tool Jacobian selected by row_mask.
 */
#include "linalg.h"
#include "model_internal.h"

/* Reject poses where J is singular or so ill-conditioned that J^-1 is noise. */
#define MANIP_CARTESIAN_MAX_COND 1e12

static double norm1(const double *A, int n)
{
    double best = 0.0;
    for (int j = 0; j < n; ++j) {
        double s = 0.0;
        for (int i = 0; i < n; ++i) s += fabs(A[i * n + j]);
        if (s > best) best = s;
    }
    return best;
}

int manip_cartesian(manip_model *m, const double *q, const double *qd, int local, unsigned row_mask,
                    double *Mx, double *Vx, double *Gx)
{
    int rc = manip_check_ready(m, q, m->n, "q");
    if (!rc) rc = manip_check_ready(m, qd, m->n, "qd");
    if (rc) return rc;
    const int n = m->n;
    int rows[6], nr = 0;
    for (int r = 0; r < 6; ++r)
        if (row_mask & (1u << r)) rows[nr++] = r;
    if (nr != n)
        return manip_fail(m, MANIP_EINVAL,
                          "Cartesian dynamics needs a square Jacobian: %d task rows selected for n = %d joints", nr, n);
    /* work_S: J (6n), Js, X = Js^-1, M (n^2 each), V, G, Jdqd, tmp (n each) */
    double *J = work_S(m), *Js = J + 6 * n, *X = Js + n * n, *M = X + n * n, *V = M + n * n;
    double *G = V + n, *tmp = G + n, *Jd6 = tmp + n;
    int piv[6];
    if ((rc = manip_jacobian(m, q, local, J)) || (rc = manip_jacobian_dot_qd(m, q, qd, local, Jd6)) ||
        (rc = manip_mass_matrix(m, q, M)) || (rc = manip_coriolis(m, q, qd, V)) || (rc = manip_gravity(m, q, G)))
        return rc;
    for (int a = 0; a < n; ++a)
        for (int j = 0; j < n; ++j) Js[a * n + j] = J[rows[a] * n + j];
    const double nJ = norm1(Js, n);
    if (lu_factor(Js, n, piv))
        return manip_fail(m, MANIP_ESINGULAR, "the Jacobian is singular at this pose (zero pivot)");
    for (int j = 0; j < n; ++j) { /* X = Js^-1, column by column */
        for (int i = 0; i < n; ++i) tmp[i] = (i == j);
        lu_solve(Js, n, piv, tmp);
        for (int i = 0; i < n; ++i) X[i * n + j] = tmp[i];
    }
    const double cond = nJ * norm1(X, n);
    if (!(cond < MANIP_CARTESIAN_MAX_COND))
        return manip_fail(m, MANIP_ESINGULAR, "the Jacobian is singular at this pose (condition number %.3g)", cond);
    /* V - M J^-1 Jdot qd */
    for (int i = 0; i < n; ++i) {
        double s = 0.0;
        for (int k = 0; k < n; ++k) s += X[i * n + k] * Jd6[rows[k]];
        tmp[i] = s;
    }
    for (int i = 0; i < n; ++i) {
        double s = 0.0;
        for (int k = 0; k < n; ++k) s += M[i * n + k] * tmp[k];
        V[i] -= s;
    }
    if (Vx) { for (int i = 0; i < n; ++i) Vx[i] = V[i]; lu_solve_t(Js, n, piv, Vx); }
    if (Gx) { for (int i = 0; i < n; ++i) Gx[i] = G[i]; lu_solve_t(Js, n, piv, Gx); }
    if (Mx) {
        /* Mx = X^T (M X) */
        double *MX = J; /* J no longer needed */
        for (int i = 0; i < n; ++i)
            for (int j = 0; j < n; ++j) {
                double s = 0.0;
                for (int k = 0; k < n; ++k) s += M[i * n + k] * X[k * n + j];
                MX[i * n + j] = s;
            }
        for (int i = 0; i < n; ++i)
            for (int j = 0; j < n; ++j) {
                double s = 0.0;
                for (int k = 0; k < n; ++k) s += X[k * n + i] * MX[k * n + j];
                Mx[i * n + j] = s;
            }
    }
    return MANIP_OK;
}
