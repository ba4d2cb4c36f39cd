/*
 * crba.c: the joint-space mass matrix M(q) by the composite rigid body
 * algorithm (Walker-Orin / Featherstone). O(n^2).
 *
 * Composite body i (links i..n) in frame i: mass m, first moment h = m c and
 * rotational inertia I_O about the frame origin. Moving it into the parent
 * frame (R = ^{i-1}R_i, P = ^{i-1}P_i, h_r = R h):
 *   h' = h_r + m P
 *   I_O' = R I_O R^T + 2 (P.h_r) 1 - h_r P^T - P h_r^T + m (|P|^2 1 - P P^T)
 * Column i is the spatial force F = I_i S_i carried inward joint by joint:
 *   f_{j-1} = R f_j,  n_{j-1} = R n_j + P x R f_j,   M_ji = S_j^T F.
 */
#include "model_internal.h"

enum { SLOT = 25 }; /* R 9, P 3, m 1, h 3, I 9 */

int manip_mass_matrix(manip_model *m, const double *q, double *M)
{
    int rc = manip_check_ready(m, q, m->n, "q");
    if (rc) return rc;
    const int n = m->n;
    double *ws = work_K(m);

    for (int i = 0; i < n; ++i) {
        const manip_body *b = &m->body[i];
        double *R = ws + SLOT * i, *P = R + 9, *mass = R + 12, *h = R + 13, *I = R + 16;
        body_local(b, q[i], R, P);
        *mass = b->mass;
        v3_copy(h, b->mcom);
        memcpy(I, b->IO, 9 * sizeof(double)); /* I_O = I_C + m (|c|^2 1 - c c^T), manip_finalize's */
    }
    for (int i = n - 1; i > 0; --i) {
        const double *R = ws + SLOT * i, *P = R + 9, *h = R + 13, *I = R + 16;
        const double mi = R[12];
        double *hp = ws + SLOT * (i - 1) + 13, *Ip = ws + SLOT * (i - 1) + 16;
        double hr[3], RI[9];
        m3_mul_v(hr, R, h);
        m3_congruence(RI, R, I);
        const double ph = v3_dot(P, hr), pp = v3_dot(P, P);
        for (int r = 0; r < 3; ++r)
            for (int k = 0; k < 3; ++k)
                Ip[3 * r + k] += RI[3 * r + k] + (r == k ? 2.0 * ph + mi * pp : 0.0) - hr[r] * P[k] - P[r] * hr[k] -
                                 mi * P[r] * P[k];
        ws[SLOT * (i - 1) + 12] += mi;
        for (int r = 0; r < 3; ++r) hp[r] += hr[r] + mi * P[r];
    }
    for (int i = 0; i < n; ++i) {
        const double *Rb = ws + SLOT * i, *h = Rb + 13, *I = Rb + 16;
        double f[3], nn[3];
        if (m->body[i].type == MANIP_REVOLUTE) {
            v3_set(nn, I[2], I[5], I[8]);
            v3_set(f, -h[1], h[0], 0.0);
            M[i * n + i] = nn[2] + m->body[i].armature;
        } else {
            v3_set(nn, h[1], -h[0], 0.0);
            v3_set(f, 0.0, 0.0, Rb[12]);
            M[i * n + i] = f[2] + m->body[i].armature;
        }
        for (int j = i; j > 0; --j) {
            const double *R = ws + SLOT * j, *P = R + 9;
            double Rf[3], Rn[3];
            m3_mul_v(Rf, R, f);
            m3_mul_v(Rn, R, nn);
            v3_cross_add(Rn, P, Rf);
            v3_copy(f, Rf);
            v3_copy(nn, Rn);
            const double Mji = (m->body[j - 1].type == MANIP_REVOLUTE) ? nn[2] : f[2];
            M[(j - 1) * n + i] = Mji;
            M[i * n + (j - 1)] = Mji;
        }
    }
    return MANIP_OK;
}
