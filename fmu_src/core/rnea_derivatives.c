/*
 * rnea_derivatives.c: the partial derivatives of inverse dynamics, dtau/dq and dtau/dqd, exactly, by
 * differentiating each line of the Newton-Euler recursion of rnea.c along one coordinate at a time (forward
 * mode; Carpentier & Mansard, RSS 2018, obtain the same derivatives by a spatial-algebra recursion).
 * Joint j moves frame j alone (Craig's ^{j-1}R_j(q_j), ^{j-1}P_j(q_j), body_local):
 *   revolute:   d ^{j-1}R_j / dq_j = ^{j-1}R_j [z]x,   d ^{j-1}P_j / dq_j = 0
 *   prismatic:  d ^{j-1}R_j / dq_j = 0,                d ^{j-1}P_j / dq_j = ^{j-1}R_j z
 * so along q_j or qd_j the outward quantities of bodies i < j are constant: per coordinate the outward pass
 * runs over bodies j..n and the inward pass over all, O(n) each, O(n^2) for the 2 n columns.
 * dtau/dqdd is the mass matrix (crba.c); the armature term adds nothing to dtau/dq or dtau/dqd.
 */
#include "model_internal.h"

enum { SLOT = MANIP_RNEA_SLOT }; /* rnea.c's per-body slots: R, P, w, dw, dv, f, n */

/* d ^{j-1}R_j and d ^{j-1}P_j along q_j (see the file's comment). */
static void frame_tangent(const manip_body *b, const double *R, double *dR, double *dP)
{
    if (b->type == MANIP_REVOLUTE) { /* R [z]x: columns (R e_y, -R e_x, 0) */
        for (int r = 0; r < 3; ++r) {
            dR[3 * r] = R[3 * r + 1];
            dR[3 * r + 1] = -R[3 * r];
            dR[3 * r + 2] = 0.0;
        }
        v3_set(dP, 0, 0, 0);
    } else {
        memset(dR, 0, 9 * sizeof(double));
        v3_set(dP, R[2], R[5], R[8]);
    }
}

/* Column j of dtau/dq (by_q) or of dtau/dqd: the tangent of the recursion (df, dn: 3 n scratch each). */
static void tangent_column(manip_model *m, const double *qd, int j, int by_q, double *df, double *dn, double *col,
                           int ld)
{
    const int n = m->n;
    const double *ws = work_K(m);
    const double zero[3] = {0, 0, 0};
    double gw[3] = {0, 0, 0}, gdw[3] = {0, 0, 0}, gdv[3] = {0, 0, 0}; /* tangents of the parent's w, dw, dv */
    double dRj[9], dPj[3];
    frame_tangent(&m->body[j], ws + SLOT * j, dRj, dPj);
    for (int i = 0; i < j; ++i) {
        v3_set(df + 3 * i, 0, 0, 0);
        v3_set(dn + 3 * i, 0, 0, 0);
    }
    for (int i = j; i < n; ++i) {
        const manip_body *b = &m->body[i];
        const double *R = ws + SLOT * i, *P = R + 9, *wi = R + 12, *acc = R + 27, *t = R + 30, *t2 = R + 33;
        const double *Iw = R + 36;
        const double *w = i ? ws + SLOT * (i - 1) + 12 : zero, *dw = i ? ws + SLOT * (i - 1) + 15 : zero;
        const int moving = by_q && i == j; /* this frame's R, P vary */
        const double *dR = dRj, *dP = moving ? dPj : zero;
        const double dqd = !by_q && i == j ? 1.0 : 0.0;
        /* acc = dv + dw x P + w x (w x P), and its tangent */
        double gt[3], gacc[3];
        v3_cross(gt, gw, P);
        v3_cross_add(gt, w, dP);
        v3_copy(gacc, gdv);
        v3_cross_add(gacc, gdw, P);
        v3_cross_add(gacc, dw, dP);
        v3_cross_add(gacc, gw, t);
        v3_cross_add(gacc, w, gt);
        /* dv_i = R^T acc, w' = R^T w, dw' = R^T dw */
        double nw[3], ndw[3], ndv[3], tmp[3];
        m3t_mul_v(ndv, R, gacc);
        m3t_mul_v(nw, R, gw);
        m3t_mul_v(ndw, R, gdw);
        if (moving) {
            m3t_mul_v(tmp, dR, acc); v3_add(ndv, ndv, tmp);
            m3t_mul_v(tmp, dR, w); v3_add(nw, nw, tmp);
            m3t_mul_v(tmp, dR, dw); v3_add(ndw, ndw, tmp);
        }
        const double qdi = qd[i];
        if (b->type == MANIP_REVOLUTE) { /* w' = w_i - qd z, the primal before the joint terms */
            const double wp0 = wi[0], wp1 = wi[1];
            ndw[0] += nw[1] * qdi + wp1 * dqd;
            ndw[1] -= nw[0] * qdi + wp0 * dqd;
            nw[2] += dqd;
        } else {
            ndv[0] += 2.0 * (nw[1] * qdi + wi[1] * dqd);
            ndv[1] -= 2.0 * (nw[0] * qdi + wi[0] * dqd);
        }
        /* F = m dv + dw x mc + w x (w x mc),  N = Ic dw + w x Ic w + c x F */
        double *gf = df + 3 * i, *gn = dn + 3 * i, gt2[3], Igw[3];
        v3_cross(gt2, nw, b->mcom);
        v3_cross(gf, nw, t2);
        v3_cross_add(gf, wi, gt2);
        v3_cross_add(gf, ndw, b->mcom);
        gf[0] += b->mass * ndv[0]; gf[1] += b->mass * ndv[1]; gf[2] += b->mass * ndv[2];
        m3_mul_v(gn, b->Ic, ndw);
        m3_mul_v(Igw, b->Ic, nw);
        v3_cross_add(gn, nw, Iw);
        v3_cross_add(gn, wi, Igw);
        v3_cross_add(gn, b->com, gf);
        v3_copy(gw, nw);
        v3_copy(gdw, ndw);
        v3_copy(gdv, ndv);
    }
    for (int i = n - 1; i >= 0; --i) {
        double *gf = df + 3 * i, *gn = dn + 3 * i;
        if (i + 1 < n) { /* f_i += R_c f_c,  n_i += R_c n_c + P_c x R_c f_c */
            const double *Rc = ws + SLOT * (i + 1), *Pc = Rc + 9, *fc = Rc + 21, *nc = Rc + 24;
            double Rf[3], gRf[3], gRn[3], tmp[3];
            m3_mul_v(Rf, Rc, fc);
            m3_mul_v(gRf, Rc, gf + 3);
            m3_mul_v(gRn, Rc, gn + 3);
            if (by_q && i + 1 == j) {
                m3_mul_v(tmp, dRj, fc); v3_add(gRf, gRf, tmp);
                m3_mul_v(tmp, dRj, nc); v3_add(gRn, gRn, tmp);
                v3_cross_add(gn, dPj, Rf);
            }
            v3_add(gf, gf, gRf);
            v3_add(gn, gn, gRn);
            v3_cross_add(gn, Pc, gRf);
        }
        col[(size_t)i * ld] = m->body[i].type == MANIP_REVOLUTE ? gn[2] : gf[2];
    }
}

int manip_rnea_derivatives(manip_model *m, const double *q, const double *qd, const double *qdd, double *dtau_dq,
                           double *dtau_dqd)
{
    int rc = manip_check_ready(m, q, m->n, "q");
    if (!rc) rc = manip_check_ready(m, qd, m->n, "qd");
    if (!rc) rc = manip_check_ready(m, qdd, m->n, "qdd");
    if (rc) return rc;
    const int n = m->n;
    double df[3 * MANIP_MAX_DOF], dn[3 * MANIP_MAX_DOF], tau[MANIP_MAX_DOF];
    manip_rnea_pass(m, q, qd, qdd, 1.0, tau); /* the primal values along which the tangents run */
    for (int j = 0; j < n; ++j) {
        if (dtau_dq) tangent_column(m, qd, j, 1, df, dn, dtau_dq + j, n);
        if (dtau_dqd) tangent_column(m, qd, j, 0, df, dn, dtau_dqd + j, n);
    }
    return MANIP_OK;
}
