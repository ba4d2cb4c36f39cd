/*
 * fd_cholesky.c: forward dynamics qdd = M^-1 (tau - V - G) with M from the
 * CRBA, V + G from Newton-Euler at qdd = 0, and a Cholesky solve.
 */
#include "linalg.h"
#include "model_internal.h"

int manip_fd_cholesky(manip_model *m, const double *q, const double *qd, const double *tau, double *qdd)
{
    int rc = manip_check_ready(m, tau, m->n, "tau");
    if (rc) return rc;
    const int n = m->n;
    double *M = work_S(m);
    rc = manip_bias(m, q, qd, qdd); /* qdd <- h = V + G */
    if (rc) return rc;
    rc = manip_mass_matrix(m, q, M);
    if (rc) return rc;
    for (int i = 0; i < n; ++i) qdd[i] = tau[i] - qdd[i];
    const int bad = chol_factor(M, n, n);
    if (bad) return manip_fail(m, MANIP_ESINGULAR, "mass matrix is not positive definite (minor %d)", bad);
    chol_solve(M, n, n, qdd);
    return MANIP_OK;
}
