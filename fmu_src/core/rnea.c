/*
 * rnea.c: inverse dynamics by the recursive Newton-Euler algorithm, exactly
 * as in the lecture (Craig's formulation, every vector in its own link frame):
 *
 * outward, i = 1..n (revolute; prismatic in brackets):
 *   w_i  = R^T w_{i-1} + qd_i z                                  [R^T w_{i-1}]
 *   dw_i = R^T dw_{i-1} + R^T w_{i-1} x qd_i z + qdd_i z          [R^T dw_{i-1}]
 *   dv_i = R^T (dv_{i-1} + dw_{i-1} x P + w_{i-1} x (w_{i-1} x P))
 *                                  [+ 2 w_i x qd_i z + qdd_i z]
 *   dv_Ci = dv_i + dw_i x P_C + w_i x (w_i x P_C)
 *   F_i = m dv_Ci,   N_i = I_C dw_i + w_i x I_C w_i
 * inward, i = n..1:
 *   f_i = R_{i+1} f_{i+1} + F_i
 *   n_i = N_i + R_{i+1} n_{i+1} + P_C x F_i + P_{i+1} x R_{i+1} f_{i+1}
 *   tau_i = n_i . z   [f_i . z]   (+ armature * qdd_i)
 * with R = ^{i-1}R_i, P = ^{i-1}P_i, and gravity as the base acceleration
 * dv_0 = -g (lecture: "Inclusion of gravity force").
 */
#include "model_internal.h"

/* Per-body slots in work_K: R 9, P 3, w 3, dw 3, dv 3 (after the joint terms), f 3, n 3 (the totals, after
 * the inward pass). */
enum { SLOT = 27 };

static void rnea_pass(manip_model *m, const double *q, const double *qd, const double *qdd, double gravity_scale,
                      double *tau)
{
    const int n = m->n;
    double *ws = work_K(m);
    double w[3] = {0, 0, 0}, dw[3] = {0, 0, 0}, dv[3];
    v3_scale(dv, m->gravity, -gravity_scale);

    for (int i = 0; i < n; ++i) {
        const manip_body *b = &m->body[i];
        double *R = ws + SLOT * i, *P = R + 9, *wi = R + 12, *dwi = R + 15, *f = R + 21, *nn = R + 24;
        const double qdi = qd ? qd[i] : 0.0, qddi = qdd ? qdd[i] : 0.0;
        body_local(b, q[i], R, P);

        double t[3], acc[3];
        v3_cross(t, w, P);
        v3_cross(acc, w, t);
        v3_cross_add(acc, dw, P);
        v3_add(acc, acc, dv);
        m3t_mul_v(dv, R, acc);
        m3t_mul_v(wi, R, w);
        m3t_mul_v(dwi, R, dw);
        if (b->type == MANIP_REVOLUTE) {
            dwi[0] += wi[1] * qdi;
            dwi[1] -= wi[0] * qdi;
            dwi[2] += qddi;
            wi[2] += qdi;
        } else {
            dv[0] += 2.0 * wi[1] * qdi;
            dv[1] -= 2.0 * wi[0] * qdi;
            dv[2] += qddi;
        }
        v3_copy(w, wi);
        v3_copy(dw, dwi);
        v3_copy(R + 18, dv);

        /* F = m dv_C = m dv + dw x (m c) + w x (w x m c);  N = Ic dw + w x Ic w */
        double wc[3], Iw[3];
        v3_cross(t, w, b->mcom);
        v3_cross(f, w, t);
        v3_cross_add(f, dw, b->mcom);
        f[0] += b->mass * dv[0]; f[1] += b->mass * dv[1]; f[2] += b->mass * dv[2];
        m3_mul_v(nn, b->Ic, dw);
        m3_mul_v(Iw, b->Ic, w);
        v3_cross_add(nn, w, Iw);
        /* moment of F about the frame origin: P_C x F */
        v3_cross(wc, b->com, f);
        v3_add(nn, nn, wc);
    }

    for (int i = n - 1; i >= 0; --i) {
        double *R = ws + SLOT * i, *f = R + 21, *nn = R + 24;
        if (i + 1 < n) {
            const double *Rc = ws + SLOT * (i + 1), *Pc = Rc + 9, *fc = Rc + 21, *nc = Rc + 24;
            double Rf[3], Rn[3];
            m3_mul_v(Rf, Rc, fc);
            m3_mul_v(Rn, Rc, nc);
            v3_add(f, f, Rf);
            v3_add(nn, nn, Rn);
            v3_cross_add(nn, Pc, Rf);
        }
        const double qddi = qdd ? qdd[i] : 0.0;
        tau[i] = (m->body[i].type == MANIP_REVOLUTE ? nn[2] : f[2]) + m->body[i].armature * qddi;
    }
}

int manip_rnea(manip_model *m, const double *q, const double *qd, const double *qdd,
               double gravity_scale, double *tau)
{
    int rc = manip_check_ready(m, q, m->n, "q");
    if (!rc) rc = manip_check_ready(m, qd, m->n, "qd");
    if (!rc) rc = manip_check_ready(m, qdd, m->n, "qdd");
    if (rc) return rc;
    rnea_pass(m, q, qd, qdd, gravity_scale, tau);
    return MANIP_OK;
}

int manip_gravity(manip_model *m, const double *q, double *G) { return manip_rnea(m, q, NULL, NULL, 1.0, G); }

int manip_coriolis(manip_model *m, const double *q, const double *qd, double *V)
{
    return manip_rnea(m, q, qd, NULL, 0.0, V);
}

int manip_bias(manip_model *m, const double *q, const double *qd, double *h)
{
    return manip_rnea(m, q, qd, NULL, 1.0, h);
}
