/*
 * dynamics.c: the arm's state derivative at (t, q, qd) in the current mode, and its Jacobian, for the
 * Co-Simulation integrator (integrator.c) and for Model Exchange (model_exchange.c) alike:
 *   q'  = qd
 *   qd' = qdd(q, qd, tau + J^T w)   (core: ABA, or the constrained solve with locked joints)
 * The inputs at t are those of fi->time, extrapolated linearly where the importer gave their derivatives
 * (Co-Simulation), and clipped to the actuators' effort limits.
 */
#include "instance.h"

#include <math.h>
#include <string.h>

int fmu_has_wrench(const fmu_instance *fi)
{
    for (int k = 0; k < 3; ++k)
        if (fi->f_ext[k] != 0.0 || fi->n_ext[k] != 0.0 || fi->df_ext[k] != 0.0 || fi->dn_ext[k] != 0.0) return 1;
    return 0;
}

/* The inputs at t_k + dt of the step that starts at t_k = fi->time: held, or extrapolated
 * linearly when the importer gave their derivatives, u(t) = u + du/dt (t - t_k). Into tau (n)
 * the joint torques, into w (6) the tool wrench [f_ext; n_ext]. */
void fmu_input_values(const fmu_instance *fi, double dt, double *tau, double *w)
{
    for (int i = 0; i < fi->n; ++i) /* the actuator's effort, clipped to its limit */
        tau[i] = manip_clip_effort(&fi->model->joint[i], fi->tau[i] + fi->dtau[i] * dt);
    for (int r = 0; r < 3; ++r) {
        w[r] = fi->f_ext[r] + fi->df_ext[r] * dt;
        w[3 + r] = fi->n_ext[r] + fi->dn_ext[r] * dt;
    }
}

/* out += J(q)^T w, the joint torques of the tool wrench w = [f; n] (base coordinates). */
int fmu_add_wrench_torque(fmu_instance *fi, const double *q, const double *w, double *out)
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
int fmu_applied_torque(fmu_instance *fi, double t, const double *q, double *out)
{
    double w[6];
    fmu_input_values(fi, t - fi->time, out, w);
    return fmu_has_wrench(fi) ? fmu_add_wrench_torque(fi, q, w, out) : 0;
}

int fmu_count_locked(const fmu_instance *fi)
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
    if (fmu_applied_torque(fi, t, q, tau)) return -1;
    if (tau_limit)
        for (int i = 0; i < n; ++i) tau_limit[i] = 0.0;
    if (fmu_count_locked(fi)) /* stuck joints or joints on a stop: ABA with them locked */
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


/* d [qd; qdd] / d [q; qd] = [[0, I], [dqdd/dq, dqdd/dqd]] at (t, x) in the current mode and inputs, analytic
 * (fmu_src/core/fd_derivatives.c): dq, dqd (n x n, row-major) and qdd (n). A locked joint's rows are 0 (stuck,
 * or on a stop); the wrench's J(q)^T w and the friction slopes are included. du (may be NULL): dqdd/dtau
 * (n x n, 0 in the columns of clipped actuators) and dqdd/d[f_ext; n_ext] (n x 6), as du and du + n n. */
int fmu_state_jacobian(fmu_instance *fi, double t, const double *x, double *dq, double *dqd, double *qdd, double *du)
{
    const int n = fi->n;
    double tau[MANIP_MAX_DOF], w[6];
    fmu_input_values(fi, t - fi->time, tau, w);
    if (manip_fd_derivatives(fi->model, x, x + n, tau, fmu_has_wrench(fi) ? w : NULL, fi->friction_model, fi->stuck,
                             fi->at_limit, fi->dir, qdd, dq, dqd, du, du ? du + (size_t)n * n : NULL))
        return -1;
    if (du) /* an actuator at its effort limit: tau beyond it changes nothing */
        for (int j = 0; j < n; ++j)
            if (fmu_effort_clipped(fi, j))
                for (int i = 0; i < n; ++i) du[(size_t)i * n + j] = 0.0;
    return 0;
}

int fmu_effort_clipped(const fmu_instance *fi, int j)
{
    const double c = fi->model->joint[j].effort_limit;
    return c > 0.0 && !isinf(c) && fabs(fi->tau[j]) >= c;
}
