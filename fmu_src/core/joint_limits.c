/*
 * joint_limits.c: hard joint stops and the actuator's effort limit.
 *
 * A stop is a unilateral constraint q_i <= upper_i (or q_i >= lower_i), solved like stick-slip: with
 * events and modes, not a stiff spring (MuJoCo's joint limits are constraints too). A joint is free, or
 * rests on its stop with qdd_i = 0 and a reaction tau_limit_i that pushes it off the stop:
 *   M qdd + V + G + tau_f = tau + tau_limit.
 * At an impact the stops' joint impulses p act through the mass matrix (Newton's law of restitution in
 * joint space, e.g. Featherstone, "Rigid Body Dynamics Algorithms", sec. 11.2):
 *   M (qd+ - qd-) = p,   qd+_i = -e_i qd-_i for the joints in contact,
 * one joint alone:  qd+ - qd- = -(1 + e) (qd-_i / (M^-1)_ii) M^-1 e_i,
 * which loses (1 - e^2) of the joint's effective kinetic energy qd-_i^2 / (2 (M^-1)_ii).
 */
#include "linalg.h"
#include "model_internal.h"

double manip_clip_effort(const manip_joint *J, double tau)
{
    const double c = J->effort_limit;
    if (!(c > 0.0) || isinf(c)) return tau;
    return tau > c ? c : (tau < -c ? -c : tau);
}

int manip_constrained_solve(manip_model *m, const double *q, const double *qd, const double *tau, int friction_kind,
                            const int *stuck, const int *at_limit, const double *dir, double *qdd, double *tau_f,
                            double *tau_limit)
{
    int rc = manip_check_ready(m, tau, m->n, "tau");
    if (rc) return rc;
    const int n = m->n;
    double *tnet = work_S(m), *hold = tnet + n; /* aba uses work_A */
    int locked[MANIP_MAX_DOF];
    for (int i = 0; i < n; ++i) {
        const int on_stop = at_limit && at_limit[i] != 0;
        locked[i] = on_stop || (stuck && stuck[i]);
        tnet[i] = tau[i];
        tau_f[i] = 0.0;
        if (tau_limit) tau_limit[i] = 0.0;
        if (!locked[i]) {
            tau_f[i] = manip_free_friction(&m->joint[i].friction, friction_kind, qd[i], dir ? dir[i] : 0.0);
            tnet[i] -= tau_f[i];
        }
    }
    if ((rc = manip_aba_locked(m, q, qd, tnet, locked, qdd, hold))) return rc;
    for (int i = 0; i < n; ++i) {
        if (!locked[i]) continue;
        if (at_limit && at_limit[i] != 0) { /* hold = tau + tau_limit: the stop takes what the joint cannot */
            if (tau_limit) tau_limit[i] = hold[i] - tau[i];
        } else {
            tau_f[i] = tau[i] - hold[i]; /* hold + tau_f = tau: friction holds it */
        }
    }
    return MANIP_OK;
}

/* W = M^-1 E_A (column a of W in row a of Wt) and G = W_AA = (M^-1)_AA, from the Cholesky factor L of M. */
static void inverse_columns(const double *L, int n, const int *A, int na, double *Wt, double *G)
{
    for (int a = 0; a < na; ++a) {
        double *w = Wt + (size_t)a * n;
        for (int j = 0; j < n; ++j) w[j] = 0.0;
        w[A[a]] = 1.0;
        chol_solve(L, n, n, w);
        for (int b = 0; b < na; ++b) G[a * na + b] = w[A[b]];
    }
}

/* qd+_i on the active set: -e_i qd-_i for a joint that hits its stop; 0 for one that rests on it or moved off
 * it and is pushed back on by the others' impulses (it does not hit: there is nothing to restitute). */
static double target(const int *contact, const double *e, const double *qd_minus, int i)
{
    return contact[i] * qd_minus[i] > 0.0 ? -e[i] * qd_minus[i] : 0.0;
}

int manip_limit_impact(manip_model *m, const double *q, const double *qd_minus, const int *contact, const double *e,
                       double *qd_plus, double *impulse)
{
    int rc = manip_check_ready(m, qd_minus, m->n, "qd");
    if (rc) return rc;
    const int n = m->n;
    double *L = work_S(m), *Wt = L + (size_t)n * n, *G = Wt + (size_t)n * n, *p = G + (size_t)n * n, *v = p + n;
    if ((rc = manip_mass_matrix(m, q, L))) return rc;
    if (chol_factor(L, n, n)) return manip_fail(m, MANIP_ESINGULAR, "impact: the mass matrix is not positive definite");
    int A[MANIP_MAX_DOF], in_A[MANIP_MAX_DOF], na = 0;
    for (int i = 0; i < n; ++i) {
        in_A[i] = contact[i] != 0 && contact[i] * qd_minus[i] >= 0.0; /* moving into the stop, or resting on it */
        v[i] = qd_minus[i];
    }
    for (int iter = 0; iter <= 2 * n + 2; ++iter) {
        na = 0;
        for (int i = 0; i < n; ++i)
            if (in_A[i]) A[na++] = i;
        for (int i = 0; i < n; ++i) v[i] = qd_minus[i];
        if (na) {
            inverse_columns(L, n, A, na, Wt, G);
            for (int a = 0; a < na; ++a) p[a] = target(contact, e, qd_minus, A[a]) - qd_minus[A[a]]; /* G p = qd+_A - qd-_A */
            if (chol_factor(G, na, na)) return manip_fail(m, MANIP_ESINGULAR, "impact: (M^-1)_AA is singular");
            chol_solve(G, na, na, p);
            for (int a = 0; a < na; ++a)
                for (int j = 0; j < n; ++j) v[j] += Wt[(size_t)a * n + j] * p[a];
        }
        /* complementarity: impulses push off the stops, and no joint in contact moves into its stop */
        double pmax = 0.0, vmax = 0.0;
        for (int a = 0; a < na; ++a) pmax = fmax(pmax, fabs(p[a]));
        for (int i = 0; i < n; ++i) vmax = fmax(vmax, fabs(v[i]));
        int worst = -1;
        double excess = 1e-12 * pmax;
        for (int a = 0; a < na; ++a)
            if (contact[A[a]] * p[a] > excess) { excess = contact[A[a]] * p[a]; worst = A[a]; }
        if (worst >= 0) { in_A[worst] = 0; continue; }
        excess = 1e-12 * vmax;
        for (int i = 0; i < n; ++i)
            if (contact[i] && !in_A[i] && contact[i] * v[i] > excess) { excess = contact[i] * v[i]; worst = i; }
        if (worst >= 0) { in_A[worst] = 1; continue; }
        for (int a = 0; a < na; ++a) /* on A the law holds exactly: no rounding left moving into a stop */
            v[A[a]] = target(contact, e, qd_minus, A[a]);
        if (impulse) {
            for (int i = 0; i < n; ++i) impulse[i] = 0.0;
            for (int a = 0; a < na; ++a) impulse[A[a]] = p[a];
        }
        for (int i = 0; i < n; ++i) qd_plus[i] = v[i];
        return MANIP_OK;
    }
    return manip_fail(m, MANIP_ESINGULAR, "impact: the active-set solve did not settle in %d solves", 2 * n + 3);
}
