/*
 * rnea_derivatives.c: the partial derivatives of inverse dynamics, dtau/dq and dtau/dqd, by the recursion of
 * Carpentier & Mansard, "Analytical derivatives of rigid body dynamics algorithms" (RSS 2018): one outward and
 * one inward pass in spatial algebra, every quantity in the base frame (Featherstone's 6-vectors, angular part
 * first, about the base origin), O(n) per body plus four 6-vector products per pair of joints.
 *
 * Outward (lambda = i - 1; v_-1 = 0, a_-1 = (0, -g)):
 *   S_i     the joint's motion subspace: (z_i, p_i x z_i) revolute, (0, z_i) prismatic
 *   psi_i   = v_lambda x S_i                           (d v_k / d q_i, non-rotating part)
 *   alpha_i = a_lambda x S_i + v_lambda x psi_i        (d a_k / d q_i, non-rotating part)
 *   v_i = v_lambda + S_i qd_i,  a_i = a_lambda + S_i qdd_i + psi_i qd_i
 *   f_i = I_i a_i + v_i x* I_i v_i
 * Along q_j every body k >= j turns with S_j, and its motion gains the non-rotating parts:
 *   d v_k = S_j x v_k + psi_j,  d a_k = S_j x a_k + psi_j x v_k + alpha_j,  d I_k = S_j x* I_k - I_k S_j x
 *   => d f_k / d q_j  = S_j x* f_k + I_k alpha_j + B_k psi_j
 *      d f_k / d qd_j = 2 I_k psi_j + B_k S_j,     B_k x = I_k (x x v_k) + x x* (I_k v_k) + v_k x* (I_k x)
 * and tau_i = S_i . F_i with F_i, Y_i, B^_i the sums of f_k, I_k, B_k over k >= i. Inward, for j <= i (S_i
 * turns with S_j too, and (S_j x S_i) . F_i cancels S_i . (S_j x* F_i)):
 *   d tau_i / d q_j  = (Y_i S_i) . alpha_j + (B^_i^T S_i) . psi_j
 *   d tau_i / d qd_j = 2 (Y_i S_i) . psi_j + (B^_i^T S_i) . S_j
 * and for j > i (S_i is fixed, F_i changes as F_j does):
 *   d tau_i / d q_j  = S_i . (S_j x* F_j + Y_j alpha_j + B^_j psi_j)
 *   d tau_i / d qd_j = S_i . (2 Y_j psi_j + B^_j S_j).
 * B_k = C_k + C_k^T + H(I_k v_k) with C_k = (v_k x*) I_k and H(h) x = x x* h, so B^ is kept as the sums of C_k
 * and of the momenta. dtau/dqdd is the mass matrix (crba.c); the armature term adds nothing here.
 *
 * The passes are stages (model_internal.h) so that fd_derivatives.c takes M and h = V + G from the same
 * outward pass at qdd = 0 (M_ij = (Y_i S_i) . S_j for j <= i, h_i = S_i . F_i: the composite-rigid-body and
 * Newton-Euler sums), solves for qdd, and adds it: a_i += sum_{l<=i} S_l qdd_l, alpha_i += da_lambda x S_i,
 * f_i += I_i da_i.
 */
#include "model_internal.h"

/* Per-body slots in work_K: S 6, psi 6, alpha 6, v 6, f 6, the inertia about the base origin (mass 1, first
 * moment h = m c 3, rotational inertia Ibar 9). */
enum { SLOT = 48, O_S = 0, O_PSI = 6, O_ALPHA = 12, O_V = 18, O_F = 24, O_MASS = 30, O_H = 31, O_IBAR = 34 };

/* Spatial inertia (mass, h, Ibar) about the origin acting on a motion x = (w, v): (Ibar w + h x v, m v - h x w). */
static inline void inertia_apply(double mass, const double *h, const double *Ibar, const double *x, double *out)
{
    m3_mul_v(out, Ibar, x);
    v3_cross_add(out, h, x + 3);
    double t[3];
    v3_cross(t, h, x);
    for (int k = 0; k < 3; ++k) out[3 + k] = mass * x[3 + k] - t[k];
}

/* Motion cross motion: a x b = (wa x wb, wa x vb + va x wb). */
static inline void motion_cross(const double *a, const double *b, double *out)
{
    v3_cross(out, a, b);
    v3_cross(out + 3, a, b + 3);
    v3_cross_add(out + 3, a + 3, b);
}

/* Motion cross force: a x* f = (wa x n + va x f, wa x f), f = (n, f). */
static inline void force_cross(const double *a, const double *f, double *out)
{
    v3_cross(out, a, f);
    v3_cross_add(out, a + 3, f + 3);
    v3_cross(out + 3, a, f + 3);
}

static inline double dot6(const double *a, const double *b)
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] + a[4] * b[4] + a[5] * b[5];
}

/* C += (v x*) I (6 x 6, row-major) by 3 x 3 blocks: with v = (w, u), W = [w]x, U = [u]x, H = [h]x,
 * I = [[Ibar, H], [-H, m 1]] and (v x*) = [[W, U], [0, W]], so
 *   (v x*) I = [[W Ibar - U H, W H + m U], [-W H, m W]],  [a]x [b]x = b a^T - (a . b) 1. */
static void add_cross_inertia(const double *v, double mass, const double *h, const double *Ibar, double *C)
{
    const double *w = v, *u = v + 3, wh = v3_dot(w, h), uh = v3_dot(u, h);
    for (int c = 0; c < 3; ++c) { /* column c of W Ibar: w x Ibar e_c */
        const double col[3] = {Ibar[c], Ibar[3 + c], Ibar[6 + c]};
        double t[3];
        v3_cross(t, w, col);
        for (int r = 0; r < 3; ++r) C[r * 6 + c] += t[r];
    }
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) {
            const double UH = h[r] * u[c] - (r == c ? uh : 0.0), WH = h[r] * w[c] - (r == c ? wh : 0.0);
            C[r * 6 + c] -= UH;
            C[r * 6 + 3 + c] += WH;
            C[(3 + r) * 6 + c] -= WH;
        }
    const double mw[3] = {mass * w[0], mass * w[1], mass * w[2]}, mu[3] = {mass * u[0], mass * u[1], mass * u[2]};
    /* m U and m W: skew blocks */
    C[0 * 6 + 4] -= mu[2]; C[0 * 6 + 5] += mu[1];
    C[1 * 6 + 3] += mu[2]; C[1 * 6 + 5] -= mu[0];
    C[2 * 6 + 3] -= mu[1]; C[2 * 6 + 4] += mu[0];
    C[3 * 6 + 4] -= mw[2]; C[3 * 6 + 5] += mw[1];
    C[4 * 6 + 3] += mw[2]; C[4 * 6 + 5] -= mw[0];
    C[5 * 6 + 3] -= mw[1]; C[5 * 6 + 4] += mw[0];
}

/* The outward pass at qdd (NULL: 0), into work_K's slots. */
void manip_rnea_derivatives_outward(manip_model *m, const double *q, const double *qd, const double *qdd)
{
    const int n = m->n;
    double *ws = work_K(m);
    double Rw[9], pw[3], v[6] = {0, 0, 0, 0, 0, 0}, a[6] = {0, 0, 0, 0, 0, 0};
    m3_identity(Rw);
    v3_set(pw, 0, 0, 0);
    v3_scale(a + 3, m->gravity, -1.0);

    for (int i = 0; i < n; ++i) {
        const manip_body *b = &m->body[i];
        double *s = ws + SLOT * i, *S = s + O_S, *psi = s + O_PSI, *alpha = s + O_ALPHA, *vi = s + O_V, *f = s + O_F;
        double *h = s + O_H, *Ibar = s + O_IBAR, R[9], P[3], Rn[9], pn[3];
        body_local(b, q[i], R, P);
        tf_compose(Rn, pn, Rw, pw, R, P);
        memcpy(Rw, Rn, sizeof Rn);
        v3_copy(pw, pn);
        const double z[3] = {Rw[2], Rw[5], Rw[8]};
        if (b->type == MANIP_REVOLUTE) {
            v3_copy(S, z);
            v3_cross(S + 3, pw, z);
        } else {
            v3_set(S, 0, 0, 0);
            v3_copy(S + 3, z);
        }
        double t[6];
        const double qddi = qdd ? qdd[i] : 0.0;
        motion_cross(v, S, psi);
        motion_cross(a, S, alpha);
        motion_cross(v, psi, t);
        for (int k = 0; k < 6; ++k) {
            alpha[k] += t[k];
            v[k] += S[k] * qd[i];
            a[k] += S[k] * qddi + psi[k] * qd[i];
        }
        memcpy(vi, v, sizeof v);
        /* inertia about the base origin: c = p + R com, Ibar = R Ic R^T - m [c]x^2 */
        double c[3], Ic[9];
        m3_mul_v(c, Rw, b->com);
        v3_add(c, c, pw);
        m3_congruence(Ic, Rw, b->Ic);
        const double mass = b->mass, cc = v3_dot(c, c);
        s[O_MASS] = mass;
        v3_scale(h, c, mass);
        for (int r = 0; r < 3; ++r)
            for (int k = 0; k < 3; ++k) Ibar[3 * r + k] = Ic[3 * r + k] + mass * ((r == k ? cc : 0.0) - c[r] * c[k]);
        /* f = I a + v x* (I v) */
        double mom[6];
        inertia_apply(mass, h, Ibar, a, f);
        inertia_apply(mass, h, Ibar, v, mom);
        force_cross(v, mom, t);
        for (int k = 0; k < 6; ++k) f[k] += t[k];
    }
}

void manip_rnea_derivatives_mass_bias(manip_model *m, double *M, double *h_out)
{
    const int n = m->n;
    const double *ws = work_K(m);
    double F[6] = {0, 0, 0, 0, 0, 0}, Ym = 0.0, Yh[3] = {0, 0, 0}, YI[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
    for (int i = n - 1; i >= 0; --i) {
        const double *s = ws + SLOT * i, *S = s + O_S;
        for (int k = 0; k < 6; ++k) F[k] += s[O_F + k];
        Ym += s[O_MASS];
        v3_add(Yh, Yh, s + O_H);
        for (int k = 0; k < 9; ++k) YI[k] += s[O_IBAR + k];
        double u[6];
        inertia_apply(Ym, Yh, YI, S, u);
        h_out[i] = dot6(S, F);
        for (int j = 0; j <= i; ++j) M[(size_t)i * n + j] = M[(size_t)j * n + i] = dot6(u, ws + SLOT * j + O_S);
        M[(size_t)i * n + i] += m->body[i].armature;
    }
}

void manip_rnea_derivatives_accelerate(manip_model *m, const double *qdd)
{
    const int n = m->n;
    double *ws = work_K(m), da[6] = {0, 0, 0, 0, 0, 0}; /* da_lambda = sum_{l<i} S_l qdd_l */
    for (int i = 0; i < n; ++i) {
        double *s = ws + SLOT * i, *S = s + O_S, t[6];
        motion_cross(da, S, t);
        for (int k = 0; k < 6; ++k) {
            s[O_ALPHA + k] += t[k];
            da[k] += S[k] * qdd[i];
        }
        inertia_apply(s[O_MASS], s + O_H, s + O_IBAR, da, t);
        for (int k = 0; k < 6; ++k) s[O_F + k] += t[k];
    }
}

void manip_rnea_derivatives_inward(manip_model *m, double *dtau_dq, double *dtau_dqd)
{
    const int n = m->n;
    const double *ws = work_K(m);
    /* inward: F, Y (mass, h, Ibar), C^ = sum of (v_k x*) I_k and H^ = sum of the momenta I_k v_k, over k >= i */
    double F[6] = {0, 0, 0, 0, 0, 0}, Ym = 0.0, Yh[3] = {0, 0, 0}, YI[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
    double C[36] = {0}, Hm[6] = {0, 0, 0, 0, 0, 0};
    for (int i = n - 1; i >= 0; --i) {
        const double *s = ws + SLOT * i, *S = s + O_S, *psi = s + O_PSI, *alpha = s + O_ALPHA, *vi = s + O_V;
        const double *f = s + O_F, *h = s + O_H, *Ibar = s + O_IBAR, mass = s[O_MASS];
        double mom[6];
        inertia_apply(mass, h, Ibar, vi, mom);
        add_cross_inertia(vi, mass, h, Ibar, C);
        for (int k = 0; k < 6; ++k) {
            F[k] += f[k];
            Hm[k] += mom[k];
        }
        Ym += mass;
        v3_add(Yh, Yh, h);
        for (int k = 0; k < 9; ++k) YI[k] += Ibar[k];

        /* u = Y S;  CS = C^ S, CtS = C^T S;  S x* H^;  w = B^^T S = CtS + CS - S x* H^ (H antisymmetric) */
        double u[6], CS[6], CtS[6], SH[6], w[6], Bpsi[6], BS[6];
        inertia_apply(Ym, Yh, YI, S, u);
        force_cross(S, Hm, SH);
        for (int r = 0; r < 6; ++r) {
            double cs = 0.0, cts = 0.0, cp = 0.0, ctp = 0.0;
            for (int k = 0; k < 6; ++k) {
                cs += C[r * 6 + k] * S[k];
                cts += C[k * 6 + r] * S[k];
                cp += C[r * 6 + k] * psi[k];
                ctp += C[k * 6 + r] * psi[k];
            }
            CS[r] = cs;
            CtS[r] = cts;
            Bpsi[r] = cp + ctp;
        }
        double psiH[6];
        force_cross(psi, Hm, psiH);
        for (int r = 0; r < 6; ++r) {
            w[r] = CtS[r] + CS[r] - SH[r];
            BS[r] = CS[r] + CtS[r] + SH[r];
            Bpsi[r] += psiH[r];
        }
        /* rows i, columns j <= i */
        for (int j = 0; j <= i; ++j) {
            const double *sj = ws + SLOT * j;
            if (dtau_dq) dtau_dq[(size_t)i * n + j] = dot6(u, sj + O_ALPHA) + dot6(w, sj + O_PSI);
            if (dtau_dqd) dtau_dqd[(size_t)i * n + j] = 2.0 * dot6(u, sj + O_PSI) + dot6(w, sj + O_S);
        }
        if (i == 0) break;
        /* column i, rows k < i: Phi = S x* F + Y alpha + B^ psi,  Omega = 2 Y psi + B^ S */
        double Phi[6], Omega[6], t[6];
        force_cross(S, F, Phi);
        inertia_apply(Ym, Yh, YI, alpha, t);
        for (int r = 0; r < 6; ++r) Phi[r] += t[r] + Bpsi[r];
        inertia_apply(Ym, Yh, YI, psi, t);
        for (int r = 0; r < 6; ++r) Omega[r] = 2.0 * t[r] + BS[r];
        for (int k = 0; k < i; ++k) {
            const double *Sk = ws + SLOT * k + O_S;
            if (dtau_dq) dtau_dq[(size_t)k * n + i] = dot6(Sk, Phi);
            if (dtau_dqd) dtau_dqd[(size_t)k * n + i] = dot6(Sk, Omega);
        }
    }
}

int manip_rnea_derivatives(manip_model *m, const double *q, const double *qd, const double *qdd, double *dtau_dq,
                           double *dtau_dqd)
{
    int rc = manip_check_ready(m, q, m->n, "q");
    if (!rc) rc = manip_check_ready(m, qd, m->n, "qd");
    if (!rc) rc = manip_check_ready(m, qdd, m->n, "qdd");
    if (rc) return rc;
    manip_rnea_derivatives_outward(m, q, qd, qdd);
    manip_rnea_derivatives_inward(m, dtau_dq, dtau_dqd);
    return MANIP_OK;
}
