/*
 * aba.c: forward dynamics by Featherstone's articulated-body algorithm, O(n).
 *
 * Spatial vectors in body coordinates, motion [w; v] (v: velocity of the
 * frame origin), force [n; f]. Each joint moves along S = [z; 0] (revolute)
 * or [0; z] (prismatic), so U = I^A S is one column of I^A and D one entry.
 * A 6x6 inertia is kept as its 3x3 blocks [[A, B], [B^T, C]].
 *
 *  1. outward: v_i = X_i v_{i-1} + S qd_i,  c_i = v_i x S qd_i,
 *              I^A_i = I_i,  p^A_i = v_i x* I_i v_i
 *  2. inward:  U = I^A S, D = S^T U + armature, u = tau - S^T p^A,
 *              I^a = I^A - U U^T / D,  p^a = p^A + I^a c + U u / D,
 *              I^A_{i-1} += X^T I^a X,  p^A_{i-1} += X^T p^a
 *  3. outward: a' = X a_{i-1} + c,  qdd = (u - U^T a') / D,  a = a' + S qdd,
 *              with a_0 = [0; -g] (gravity as base acceleration).
 *
 * Locked joints (manip_aba_locked, used for stuck joints in stick-slip): qdd_i = 0,
 * so body i moves rigidly with its parent. Pass 2 hands I^A and p^A + I^A c to the
 * parent without the projection, and pass 3 returns the joint torque that holds it,
 * tau_hold = S^T (I^A a + p^A)  (the force transmitted across the joint).
 */
#include "model_internal.h"

/* work_A slots per body; after the last body, ABA_FACTORED: 1 while the slots hold a call's factorization
 * (R, P, U, D at its q and locked set, O_Q and O_LK), 0 before the first call and after manip_finalize. The
 * response's own force and torque (O_PR, O_UR) do not disturb it. */
enum { O_R = 0, O_P = 9, O_A = 12, O_B = 21, O_C = 30, O_PA = 39, O_C6 = 45, O_U = 51, O_D = 57, O_u = 58, O_V = 59,
       O_Q = 65, O_LK = 66, O_PR = 67, O_UR = 73, O_CS = 74, SLOT = 76 };
#define ABA_FACTORED(m) (work_A(m)[SLOT * (m)->n])

/* A motion [w; v] of the parent, in body coordinates: [R^T w; R^T (v + w x P)]. */
static inline void motion_from_parent(const double *R, const double *P, const double *w, const double *v, double *wi,
                                      double *vi)
{
    double t[3];
    v3_cross(t, w, P);
    v3_add(t, t, v);
    m3t_mul_v(vi, R, t);
    m3t_mul_v(wi, R, w);
}

/* The parent's force += X^T [n; f] = [R n + P x R f; R f]. */
static inline void force_to_parent(const double *R, const double *P, const double *nf, double *parent)
{
    double Rn[3], Rf[3];
    m3_mul_v(Rn, R, nf);
    m3_mul_v(Rf, R, nf + 3);
    v3_cross_add(Rn, P, Rf);
    v3_add(parent, parent, Rn);
    v3_add(parent + 3, parent + 3, Rf);
}

/* out = R X R^T for R = Rx Rz(q) with Rx a signed permutation (b->is_perm): Y = Rz X Rz^T turns rows and
 * columns 0 and 1 by q (cs = cos, sin), then out_ij = sign_i sign_j Y[perm_i][perm_j]. */
static inline void congruence_perm(double *out, const manip_body *b, const double *cs, const double *X)
{
    const double c = cs[0], s = cs[1];
    double T[9], Y[9];
    for (int j = 0; j < 3; ++j) {
        T[j] = c * X[j] - s * X[3 + j];
        T[3 + j] = s * X[j] + c * X[3 + j];
        T[6 + j] = X[6 + j];
    }
    for (int i = 0; i < 3; ++i) {
        Y[3 * i] = c * T[3 * i] - s * T[3 * i + 1];
        Y[3 * i + 1] = s * T[3 * i] + c * T[3 * i + 1];
        Y[3 * i + 2] = T[3 * i + 2];
    }
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            out[3 * i + j] = b->perm_sign[i] * b->perm_sign[j] * Y[3 * b->perm[i] + b->perm[j]];
}

/* The same for a symmetric X, kept exactly symmetric: Y's upper triangle, mirrored. */
static inline void congruence_perm_sym(double *out, const manip_body *b, const double *cs, const double *X)
{
    const double c = cs[0], s = cs[1];
    /* rows 0 and 1 of T = Rz X */
    const double t00 = c * X[0] - s * X[3], t01 = c * X[1] - s * X[4], t02 = c * X[2] - s * X[5];
    const double t11 = s * X[1] + c * X[4], t12 = s * X[2] + c * X[5];
    const double t10 = s * X[0] + c * X[3];
    double Y[9];
    Y[0] = c * t00 - s * t01;
    Y[1] = Y[3] = s * t00 + c * t01;
    Y[2] = Y[6] = t02;
    Y[4] = s * t10 + c * t11;
    Y[5] = Y[7] = t12;
    Y[8] = X[8];
    for (int i = 0; i < 3; ++i)
        for (int j = i; j < 3; ++j)
            out[3 * i + j] = out[3 * j + i] = b->perm_sign[i] * b->perm_sign[j] * Y[3 * b->perm[i] + b->perm[j]];
}

/* out = R X R^T for a symmetric X, kept exactly symmetric. */
static inline void congruence_sym(double *out, const double *R, const double *X)
{
    double t[9];
    m3_mul(t, R, X);
    for (int i = 0; i < 3; ++i)
        for (int j = i; j < 3; ++j)
            out[3 * i + j] = out[3 * j + i] =
                t[3 * i] * R[3 * j] + t[3 * i + 1] * R[3 * j + 1] + t[3 * i + 2] * R[3 * j + 2];
}

/* Parent += X^T I X for rotation R (parent <- child; R = Rx Rz(q), cs its turn) and offset P:
 *   A_p += A1 - B1 [P]x + [P]x B1^T - [P]x C1 [P]x,  B_p += B1 + [P]x C1,  C_p += C1
 * with A1, B1, C1 the blocks turned by R (A and C symmetric: their upper triangles, mirrored). */
static void inertia_to_parent(const manip_body *b, const double *cs, const double *R, const double *P,
                              const double *A, const double *B, const double *C, double *Ap, double *Bp, double *Cp)
{
    double A1[9], B1[9], C1[9], PC[9], T[9];
    if (b->is_perm) {
        congruence_perm_sym(A1, b, cs, A);
        congruence_perm(B1, b, cs, B);
        congruence_perm_sym(C1, b, cs, C);
    }
    else {
        congruence_sym(A1, R, A);
        m3_congruence(B1, R, B);
        congruence_sym(C1, R, C);
    }
    /* PC = [P]x C1 */
    for (int k = 0; k < 3; ++k) {
        const double c0 = C1[k], c1 = C1[3 + k], c2 = C1[6 + k];
        PC[k] = P[1] * c2 - P[2] * c1;
        PC[3 + k] = P[2] * c0 - P[0] * c2;
        PC[6 + k] = P[0] * c1 - P[1] * c0;
    }
    /* T = B1 [P]x, [P]x = [[0,-P2,P1],[P2,0,-P0],[-P1,P0,0]]; [P]x B1^T = -T^T */
    for (int r = 0; r < 3; ++r) {
        const double b0 = B1[3 * r], b1 = B1[3 * r + 1], b2 = B1[3 * r + 2];
        T[3 * r] = b1 * P[2] - b2 * P[1];
        T[3 * r + 1] = -b0 * P[2] + b2 * P[0];
        T[3 * r + 2] = b0 * P[1] - b1 * P[0];
    }
    for (int r = 0; r < 3; ++r) {
        const double *pc = PC + 3 * r;
        /* ([P]x C1 [P]x)_{rk} = (PC [P]x)_{rk}, symmetric */
        const double pcp[3] = {pc[1] * P[2] - pc[2] * P[1], -pc[0] * P[2] + pc[2] * P[0], pc[0] * P[1] - pc[1] * P[0]};
        for (int k = r; k < 3; ++k) {
            const double a = A1[3 * r + k] - T[3 * r + k] - T[3 * k + r] - pcp[k];
            Ap[3 * r + k] += a;
            if (k != r) Ap[3 * k + r] += a;
        }
        for (int k = 0; k < 3; ++k) {
            Bp[3 * r + k] += B1[3 * r + k] + PC[3 * r + k];
            Cp[3 * r + k] += C1[3 * r + k];
        }
    }
}

static int aba_kernel(manip_model *m, const double *q, const double *qd, const double *tau, const int *locked,
                      double *qdd, double *hold)
{
    /* q, qd and tau are checked where the result is not finite: each reaches its own joint's q'' or
     * holding torque, so a NaN or infinity in one does (the usual case pays for no pass over them). */
    int rc = manip_check_ready(m, NULL, 0, NULL);
    if (rc) return rc;
    const int n = m->n;
    double *ws = work_A(m);

    /* pass 1 */
    double w[3] = {0, 0, 0}, v[3] = {0, 0, 0};
    for (int i = 0; i < n; ++i) {
        const manip_body *b = &m->body[i];
        double *s = ws + SLOT * i;
        double *R = s + O_R, *P = s + O_P, *A = s + O_A, *B = s + O_B, *C = s + O_C, *pA = s + O_PA, *c6 = s + O_C6;
        double *vi = s + O_V;
        body_local_cs(b, q[i], R, P, s + O_CS);
        s[O_Q] = q[i];
        s[O_LK] = locked && locked[i];
        double wi[3], vv[3];
        motion_from_parent(R, P, w, v, wi, vv);
        const double qdi = qd[i];
        if (b->type == MANIP_REVOLUTE) {
            wi[2] += qdi;
            /* c = [w x qd z; v x qd z] */
            v3_set(c6, wi[1] * qdi, -wi[0] * qdi, 0.0);
            v3_set(c6 + 3, vv[1] * qdi, -vv[0] * qdi, 0.0);
        } else {
            vv[2] += qdi;
            v3_set(c6, 0.0, 0.0, 0.0);
            v3_set(c6 + 3, wi[1] * qdi, -wi[0] * qdi, 0.0);
        }
        v3_copy(w, wi);
        v3_copy(v, vv);
        v3_copy(vi, wi);
        v3_copy(vi + 3, vv);
        /* I_i: A = I_O, B = [h]x, C = m 1 */
        const double *h = b->mcom;
        memcpy(A, b->IO, 9 * sizeof(double));
        for (int r = 0; r < 3; ++r)
            for (int k = 0; k < 3; ++k) C[3 * r + k] = r == k ? b->mass : 0.0;
        B[0] = 0; B[1] = -h[2]; B[2] = h[1];
        B[3] = h[2]; B[4] = 0; B[5] = -h[0];
        B[6] = -h[1]; B[7] = h[0]; B[8] = 0;
        /* pA = v x* (I v) = [w x n + v x f; w x f], I v = [I_O w + h x v; m v - h x w] */
        double nn[3], f[3];
        m3_mul_v(nn, A, w);
        v3_cross_add(nn, h, v);
        v3_cross(f, w, h);
        for (int r = 0; r < 3; ++r) f[r] += b->mass * v[r];
        v3_cross(pA, w, nn);
        v3_cross_add(pA, v, f);
        v3_cross(pA + 3, w, f);
    }

    /* pass 2 */
    for (int i = n - 1; i >= 0; --i) {
        const manip_body *b = &m->body[i];
        double *s = ws + SLOT * i;
        double *A = s + O_A, *B = s + O_B, *C = s + O_C, *pA = s + O_PA, *U = s + O_U;
        /* U = I^A S: column 2 (revolute) or 5 (prismatic) of [[A,B],[B^T,C]] */
        if (b->type == MANIP_REVOLUTE) {
            v3_set(U, A[2], A[5], A[8]);
            v3_set(U + 3, B[6], B[7], B[8]); /* column 2 of B^T = row 2 of B */
        } else {
            v3_set(U, B[2], B[5], B[8]);
            v3_set(U + 3, C[2], C[5], C[8]);
        }
        const int k = b->type == MANIP_REVOLUTE ? 2 : 5;
        const int lock = locked && locked[i];
        const double D = U[k] + b->armature;
        s[O_D] = D;
        s[O_u] = tau[i] - pA[k];
        if (i == 0) break;
        const double invD = lock ? 0.0 : 1.0 / D, uD = s[O_u] * invD;
        /* I^a = I^A - U (U / D)^T  (locked: I^a = I^A); A and C stay symmetric */
        if (!lock) {
            double Ud[6];
            for (int r = 0; r < 6; ++r) Ud[r] = U[r] * invD;
            for (int r = 0; r < 3; ++r) {
                for (int c = r; c < 3; ++c) {
                    A[3 * r + c] -= U[r] * Ud[c];
                    C[3 * r + c] -= U[3 + r] * Ud[3 + c];
                    A[3 * c + r] = A[3 * r + c];
                    C[3 * c + r] = C[3 * r + c];
                }
                for (int c = 0; c < 3; ++c) B[3 * r + c] -= U[r] * Ud[3 + c];
            }
        }
        /* p^a = p^A + I^a c + U u / D, c's z components 0 (pass 1) */
        double nn[3], f[3];
        const double *c6 = s + O_C6;
        for (int r = 0; r < 3; ++r) {
            nn[r] = A[3 * r] * c6[0] + A[3 * r + 1] * c6[1] + (B[3 * r] * c6[3] + B[3 * r + 1] * c6[4]);
            f[r] = B[r] * c6[0] + B[3 + r] * c6[1] + (C[3 * r] * c6[3] + C[3 * r + 1] * c6[4]);
        }
        double pa[6];
        for (int r = 0; r < 3; ++r) {
            pa[r] = pA[r] + nn[r] + U[r] * uD;
            pa[3 + r] = pA[3 + r] + f[r] + U[3 + r] * uD;
        }
        /* parent += X^T I^a X, X^T p^a = [R n + P x R f; R f] */
        double *sp = ws + SLOT * (i - 1);
        const double *R = s + O_R, *P = s + O_P;
        inertia_to_parent(b, s + O_CS, R, P, A, B, C, sp + O_A, sp + O_B, sp + O_C);
        force_to_parent(R, P, pa, sp + O_PA);
    }

    /* pass 3 */
    double al[3] = {0, 0, 0}, a[3];
    v3_scale(a, m->gravity, -1.0);
    for (int i = 0; i < n; ++i) {
        const manip_body *b = &m->body[i];
        const double *s = ws + SLOT * i, *R = s + O_R, *P = s + O_P, *U = s + O_U, *c6 = s + O_C6;
        double ai[3], ali[3];
        motion_from_parent(R, P, al, a, ali, ai);
        v3_add(ali, ali, c6);
        v3_add(ai, ai, c6 + 3);
        const double Uw = v3_dot(U, ali), Uv = v3_dot(U + 3, ai); /* U^T a */
        double qddi = 0.0;
        if (locked && locked[i])
            hold[i] = tau[i] - s[O_u] + Uw + Uv; /* tau_hold = S^T (I^A a + p^A) = U^T a + S^T p^A */
        else
            qddi = (s[O_u] - Uw - Uv) / s[O_D];
        qdd[i] = qddi;
        if (b->type == MANIP_REVOLUTE) ali[2] += qddi;
        else ai[2] += qddi;
        v3_copy(al, ali);
        v3_copy(a, ai);
    }
    for (int i = 0; i < n; ++i)
        if (!isfinite(qdd[i]) || (locked && locked[i] && !isfinite(hold[i]))) {
            ABA_FACTORED(m) = 0.0;
            rc = manip_check_ready(m, q, n, "q");
            if (!rc) rc = manip_check_ready(m, qd, n, "qd");
            if (!rc) rc = manip_check_ready(m, tau, n, "tau");
            if (rc) return rc;
            return manip_fail(m, MANIP_ESINGULAR, "%s of joint %d is not finite: the articulated inertia is "
                              "singular there, or the state and inputs overflow the recursion",
                              isfinite(qdd[i]) ? "the holding torque" : "q''", i + 1);
        }
    ABA_FACTORED(m) = 1.0;
    return MANIP_OK;
}

int manip_aba(manip_model *m, const double *q, const double *qd, const double *tau, double *qdd)
{
    return aba_kernel(m, q, qd, tau, NULL, qdd, NULL);
}

int manip_aba_locked(manip_model *m, const double *q, const double *qd, const double *tau, const int *locked,
                     double *qdd, double *tau_hold)
{
    return aba_kernel(m, q, qd, tau, locked, qdd, tau_hold);
}

void manip_aba_forget(manip_model *m)
{
    ABA_FACTORED(m) = 0.0;
}

/* Passes 2 and 3 on the last call's articulated inertias with every term that does not depend on tau removed
 * (velocity products, gravity): p'^A_i = sum over children of X^T p'^a, u'_i = dtau_i - S^T p'^A_i,
 * p'^a_i = p'^A_i + U_i u'_i / D_i (locked: p'^A_i), then a'_i = X a'_{i-1}, dqdd_i = (u'_i - U_i^T a'_i) / D_i
 * (locked: dhold_i = dtau_i - u'_i + U_i^T a'_i, the derivative of pass 3's tau_hold = M_LF dqdd_F),
 * a'_i += S dqdd_i. */
int manip_aba_response(manip_model *m, const double *dtau, double *dqdd, double *dhold, double *q_factored,
                       int *locked_factored)
{
    int rc = manip_check_ready(m, dtau, m->n, "dtau");
    if (rc) return rc;
    if (ABA_FACTORED(m) != 1.0)
        return manip_fail(m, MANIP_ESTATE, "no articulated-body factorization to respond with: call manip_aba or "
                          "manip_aba_locked first (manip_finalize discards it)");
    const int n = m->n;
    double *ws = work_A(m);
    for (int i = 0; i < n; ++i)
        for (int r = 0; r < 6; ++r) ws[SLOT * i + O_PR + r] = 0.0;
    for (int i = n - 1; i >= 0; --i) {
        const manip_body *b = &m->body[i];
        double *s = ws + SLOT * i, *pr = s + O_PR;
        const double *U = s + O_U;
        const int k = b->type == MANIP_REVOLUTE ? 2 : 5;
        s[O_UR] = dtau[i] - pr[k];
        if (i == 0) break;
        double pa[6];
        const double uD = s[O_LK] != 0.0 ? 0.0 : s[O_UR] / s[O_D];
        for (int r = 0; r < 6; ++r) pa[r] = pr[r] + U[r] * uD;
        force_to_parent(s + O_R, s + O_P, pa, ws + SLOT * (i - 1) + O_PR);
    }
    double al[3] = {0, 0, 0}, a[3] = {0, 0, 0};
    for (int i = 0; i < n; ++i) {
        const manip_body *b = &m->body[i];
        const double *s = ws + SLOT * i, *U = s + O_U;
        double ai[3], ali[3];
        motion_from_parent(s + O_R, s + O_P, al, a, ali, ai);
        const double Ua = v3_dot(U, ali) + v3_dot(U + 3, ai);
        double d = 0.0;
        if (s[O_LK] != 0.0) {
            if (dhold) dhold[i] = dtau[i] - s[O_UR] + Ua;
        }
        else
            d = (s[O_UR] - Ua) / s[O_D];
        dqdd[i] = d;
        if (b->type == MANIP_REVOLUTE) ali[2] += d;
        else ai[2] += d;
        v3_copy(al, ali);
        v3_copy(a, ai);
        if (q_factored) q_factored[i] = s[O_Q];
        if (locked_factored) locked_factored[i] = s[O_LK] != 0.0;
    }
    return MANIP_OK;
}
