/*
 * controller.c: a controller FMU of the arm, from the same core and the same robot description, so that
 * its M, V and G are the plant's (change its robot parameters alone to study a model mismatch):
 *   gravity  tau = G(q)
 *   pd       tau = G(q) + Kp (q_ref - q) + Kd (qd_ref - qd)                  (gravity-compensated PD)
 *   ct       tau = M(q) a + V(q, qd) + G(q),  a = qdd_ref + Kp (q_ref - q) + Kd (qd_ref - qd)
 *            (computed torque: one Newton-Euler pass, tau = RNEA(q, qd, a))
 * then |tau_i| <= tau_max_i. The law is algebraic: tau at a communication point follows the inputs at
 * that point (direct feedthrough), and doStep only advances time. The reference is the inputs q_ref,
 * qd_ref, qdd_ref, or with ref_internal q_ref(t) = ref_q0 + A (1 - cos w t), w = 2 pi ref_frequency (the
 * harness's `--input ct` trajectory), so that an arm and its controller make a system without a third FMU.
 */
#include "instance.h"

#include <math.h>
#include <stdlib.h>

const char *fmu_controller_name(int law)
{
    switch (law) {
    case FMU_CONTROL_GRAVITY: return "gravity";
    case FMU_CONTROL_PD: return "pd";
    case FMU_CONTROL_CT: return "ct";
    default: return "arm";
    }
}

int fmu_controller_create(fmu_instance *fi)
{
    const size_t n = (size_t)fi->n;
    fmu_controller *c = calloc(1, sizeof *c);
    if (!c) return -1;
    fi->ctrl = c;
    double **arrays[] = {&c->q, &c->qd, &c->q_ref, &c->qd_ref, &c->qdd_ref, &c->tau, &c->kp, &c->kd, &c->tau_max,
                         &c->ref_q0, &c->ref_amplitude, &c->a};
    for (size_t k = 0; k < sizeof arrays / sizeof arrays[0]; ++k)
        if (!(*arrays[k] = calloc(n, sizeof(double)))) return -1;
    if (!(c->ref = calloc(3 * n, sizeof(double)))) return -1;
    for (size_t i = 0; i < n; ++i) {
        c->kp[i] = 100.0; /* the harness's pd defaults: Kp 100, Kd 2 sqrt(Kp) */
        c->kd[i] = 20.0;
        c->tau_max[i] = INFINITY;
    }
    c->ref_frequency = 0.25;
    return 0;
}

void fmu_controller_free(fmu_instance *fi)
{
    fmu_controller *c = fi->ctrl;
    if (!c) return;
    free(c->q); free(c->qd); free(c->q_ref); free(c->qd_ref); free(c->qdd_ref); free(c->tau);
    free(c->kp); free(c->kd); free(c->tau_max); free(c->ref_q0); free(c->ref_amplitude); free(c->a); free(c->ref);
    free(c);
    fi->ctrl = NULL;
}

/* The reference at time t: the inputs, or q_ref = q0 + A (1 - cos w t), qd_ref = A w sin w t,
 * qdd_ref = A w^2 cos w t (ref: 3 n). */
static void reference(const fmu_instance *fi, double t, double *ref)
{
    const fmu_controller *c = fi->ctrl;
    const int n = fi->n;
    if (!c->ref_internal) {
        for (int i = 0; i < n; ++i) {
            ref[i] = c->q_ref[i];
            ref[n + i] = c->qd_ref[i];
            ref[2 * n + i] = c->qdd_ref[i];
        }
        return;
    }
    const double w = 2.0 * 3.14159265358979323846 * c->ref_frequency, cw = cos(w * t), sw = sin(w * t);
    for (int i = 0; i < n; ++i) {
        const double A = c->ref_amplitude[i];
        ref[i] = c->ref_q0[i] + A * (1.0 - cw);
        ref[n + i] = A * w * sw;
        ref[2 * n + i] = A * w * w * cw;
    }
}

int fmu_controller_torque(fmu_instance *fi)
{
    fmu_controller *c = fi->ctrl;
    manip_model *m = fi->model;
    const int n = fi->n;
    double *ref = c->ref, *a = c->a;
    reference(fi, fi->time, ref);
    int rc;
    switch (fi->controller) {
    case FMU_CONTROL_GRAVITY:
        rc = manip_gravity(m, c->q, c->tau);
        break;
    case FMU_CONTROL_PD:
        if ((rc = manip_gravity(m, c->q, c->tau))) break;
        for (int i = 0; i < n; ++i) c->tau[i] += c->kp[i] * (ref[i] - c->q[i]) + c->kd[i] * (ref[n + i] - c->qd[i]);
        break;
    default: /* computed torque */
        for (int i = 0; i < n; ++i)
            a[i] = ref[2 * n + i] + c->kp[i] * (ref[i] - c->q[i]) + c->kd[i] * (ref[n + i] - c->qd[i]);
        rc = manip_rnea(m, c->q, c->qd, a, 1.0, c->tau);
        break;
    }
    if (rc) return -1;
    for (int i = 0; i < n; ++i) {
        const double lim = c->tau_max[i];
        if (lim > 0.0 && !isinf(lim)) c->tau[i] = c->tau[i] > lim ? lim : (c->tau[i] < -lim ? -lim : c->tau[i]);
    }
    return 0;
}
