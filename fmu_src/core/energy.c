/*
 * energy.c: kinetic and potential energy (lecture, Lagrangian formulation):
 *   k = sum_i 1/2 m_i v_Ci^T v_Ci + 1/2 w_i^T I_Ci w_i  (+ 1/2 armature_i qd_i^2) = 1/2 qd^T M qd
 *   u = - sum_i m_i g^T p_Ci
 * computed link by link with the outward velocity recursion, independently of M.
 */
#include "model_internal.h"

int manip_energy(manip_model *m, const double *q, const double *qd, double *kinetic, double *potential)
{
    int rc = manip_check_ready(m, q, m->n, "q");
    if (!rc) rc = manip_check_ready(m, qd, m->n, "qd");
    if (rc) return rc;
    double w[3] = {0, 0, 0}, v[3] = {0, 0, 0}, Rw[9], pw[3] = {0, 0, 0};
    double K = 0.0, U = 0.0;
    m3_identity(Rw);
    for (int i = 0; i < m->n; ++i) {
        const manip_body *b = &m->body[i];
        double R[9], P[3], t[3], Rn[9], pn[3];
        body_local(b, q[i], R, P);
        /* v_i = R^T (v + w x P) (+ qd z);  w_i = R^T w (+ qd z) */
        v3_cross(t, w, P);
        v3_add(t, t, v);
        m3t_mul_v(v, R, t);
        m3t_mul_v(w, R, w);
        if (b->type == MANIP_REVOLUTE) w[2] += qd[i];
        else v[2] += qd[i];
        double vc[3], Iw[3];
        v3_cross(vc, w, b->com);
        v3_add(vc, vc, v);
        m3_mul_v(Iw, b->Ic, w);
        K += 0.5 * b->mass * v3_dot(vc, vc) + 0.5 * v3_dot(w, Iw) + 0.5 * b->armature * qd[i] * qd[i];
        tf_compose(Rn, pn, Rw, pw, R, P);
        memcpy(Rw, Rn, sizeof Rn);
        v3_copy(pw, pn);
        double pc[3];
        m3_mul_v(pc, Rw, b->com);
        v3_add(pc, pc, pw);
        U -= b->mass * v3_dot(m->gravity, pc);
    }
    if (kinetic) *kinetic = K;
    if (potential) *potential = U;
    return MANIP_OK;
}
