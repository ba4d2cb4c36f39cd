/*
 * friction.c: joint friction (lecture, "Friction"), a passive force kept in
 * its own place.
 *   viscous:  tau_f = c_v qd
 *   Coulomb:  tau_f = c sgn(qd), c = static coefficient at rest, dynamic while sliding,
 *             with an optional Stribeck curve c(qd) = c_d + (c_s - c_d) exp(-(qd/v_s)^2)
 *   smooth:   sgn(qd) -> tanh(qd / v_eps), no events
 *   stick-slip: a stuck joint holds (qdd_i = 0); its friction is the reaction
 *             from the torque balance, valid while |tau_f_i| <= c_s.
 * Sign convention: tau = M qdd + V + G + tau_f (friction on the left, as in the lecture).
 */
#include "model_internal.h"

/* exp(-r^2), the Stribeck decay. Beyond r^2 = 746 it is exactly 0 in double (the least subnormal is
 * exp(-745.13)), and libm's exp would reach it through its underflow path, which sets errno: a joint
 * sliding at a thousand Stribeck velocities paid for that in every right-hand side. */
static double stribeck_decay(double r) { return r * r < 746.0 ? exp(-r * r) : 0.0; }

static double coulomb_level(const manip_friction *f, double qd)
{
    if (f->stribeck_velocity > 0.0) {
        const double r = qd / f->stribeck_velocity;
        return f->coulomb + (f->static_ - f->coulomb) * stribeck_decay(r);
    }
    return f->coulomb;
}

double manip_friction_sliding(const manip_friction *f, double qd, double dir)
{
    const double s = qd > 0.0 ? 1.0 : (qd < 0.0 ? -1.0 : (dir > 0.0 ? 1.0 : (dir < 0.0 ? -1.0 : 0.0)));
    return f->viscous * qd + s * coulomb_level(f, qd);
}

/* Within a sliding mode the Coulomb sign is the mode's direction, not sgn(qd): the
 * right-hand side stays smooth for the integrator, and the stop indicator g = qd
 * marks where the mode ends. */
double manip_friction_mode(const manip_friction *f, double qd, double dir)
{
    if (dir == 0.0) return manip_friction_sliding(f, qd, 0.0);
    return f->viscous * qd + (dir > 0.0 ? 1.0 : -1.0) * coulomb_level(f, qd);
}

double manip_friction_smooth(const manip_friction *f, double qd)
{
    return f->viscous * qd + tanh(qd / f->smooth_velocity) * coulomb_level(f, qd);
}

/* d c(qd) / d qd of the Stribeck curve */
static double coulomb_slope(const manip_friction *f, double qd)
{
    if (!(f->stribeck_velocity > 0.0)) return 0.0;
    const double r = qd / f->stribeck_velocity;
    return (f->static_ - f->coulomb) * stribeck_decay(r) * (-2.0 * r / f->stribeck_velocity);
}

double manip_friction_slope(const manip_friction *f, int kind, double qd, double dir)
{
    switch (kind) {
    case MANIP_FRICTION_NONE: return 0.0;
    case MANIP_FRICTION_SMOOTH: { /* v + c(qd) sech^2(qd / v_eps) / v_eps + tanh(qd / v_eps) c'(qd) */
        const double th = tanh(qd / f->smooth_velocity);
        return f->viscous + (1.0 - th * th) / f->smooth_velocity * coulomb_level(f, qd) + th * coulomb_slope(f, qd);
    }
    default: { /* within a mode the Coulomb sign is constant: v + s c'(qd) */
        const double s = dir > 0.0 ? 1.0 : (dir < 0.0 ? -1.0 : (qd > 0.0 ? 1.0 : (qd < 0.0 ? -1.0 : 0.0)));
        return f->viscous + s * coulomb_slope(f, qd);
    }
    }
}

int manip_friction_torques(manip_model *m, int kind, const double *qd, double *tau_f)
{
    int rc = manip_check_ready(m, qd, m->n, "qd");
    if (rc) return rc;
    for (int i = 0; i < m->n; ++i) {
        const manip_friction *f = &m->joint[i].friction;
        switch (kind) {
        case MANIP_FRICTION_NONE: tau_f[i] = 0.0; break;
        case MANIP_FRICTION_SMOOTH: tau_f[i] = manip_friction_smooth(f, qd[i]); break;
        default:
            return manip_fail(m, MANIP_EINVAL,
                              "friction model %d has no closed form: use manip_stick_slip_solve for stick-slip", kind);
        }
    }
    return MANIP_OK;
}

/* The partitioned equations  M_FF qdd_F = (tau - V - G - tau_f)_F,  qdd_S = 0,
 * tau_f_S = (tau - V - G)_S - M_SF qdd_F  are one pass of ABA with the stuck joints
 * locked: the solve with joints stuck or on their stops (joint_limits.c), none on a stop. */
int manip_stick_slip_solve(manip_model *m, const double *q, const double *qd, const double *tau, const int *stuck,
                           const double *dir, double *qdd, double *tau_f)
{
    return manip_constrained_solve(m, q, qd, tau, MANIP_FRICTION_STICK_SLIP, stuck, NULL, dir, qdd, tau_f, NULL);
}

void manip_stick_slip_indicators(const manip_model *m, const int *stuck, const double *dir, const double *qd,
                                 const double *tau_f, double *g)
{
    for (int i = 0; i < m->n; ++i) {
        const double d = dir && dir[i] != 0.0 ? dir[i] : 1.0;
        g[i] = stuck[i] ? m->joint[i].friction.static_ - fabs(tau_f[i]) : d * qd[i];
    }
}

int manip_stick_slip_modes(manip_model *m, const double *q, const double *qd, const double *tau, int *stuck,
                           double *dir, double *qdd, double *tau_f, int *released)
{
    int rc = manip_check_ready(m, qd, m->n, "qd");
    if (rc) return rc;
    const int n = m->n;
    int count = 0;
    for (int i = 0; i < n; ++i)
        if (qd[i] != 0.0) {
            stuck[i] = 0;
            dir[i] = qd[i] > 0.0 ? 1.0 : -1.0;
        }
    /* Release the most violated stuck joint until every stuck joint holds; each
     * joint is released at most once, so this ends after at most n solves. */
    for (;;) {
        rc = manip_stick_slip_solve(m, q, qd, tau, stuck, dir, qdd, tau_f);
        if (rc) return rc;
        int worst = -1;
        double excess = 0.0;
        for (int i = 0; i < n; ++i) {
            if (!stuck[i]) continue;
            const double e = fabs(tau_f[i]) - m->joint[i].friction.static_;
            if (e > excess) { excess = e; worst = i; }
        }
        if (worst < 0) break;
        stuck[worst] = 0;
        dir[worst] = tau_f[worst] > 0.0 ? 1.0 : -1.0;
        ++count;
    }
    if (released) *released = count;
    return MANIP_OK;
}
