/*
 * test_core.c: C-level checks of the core against the lecture's RR arm
 * (closed-form tau_1, tau_2, M, V, G) and of its error handling.
 */
#include "manip.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int failures = 0, checks = 0;

static void check_close(const char *what, double got, double want, double rtol)
{
    ++checks;
    if (!(fabs(got - want) <= rtol * (1.0 + fabs(want)))) {
        ++failures;
        fprintf(stderr, "FAIL %s: got %.17g want %.17g\n", what, got, want);
    }
}

static void check_true(const char *what, int cond)
{
    ++checks;
    if (!cond) { ++failures; fprintf(stderr, "FAIL %s\n", what); }
}

static double urand(double lo, double hi) { return lo + (hi - lo) * (double)rand() / (double)RAND_MAX; }

/* The lecture's RR arm: MDH, point masses at l1 X1 and l2 X2, gravity -g Y0. */
static manip_model *rr_arm(double l1, double l2, double m1, double m2, double g)
{
    manip_model *m = manip_create(2, NULL, 0);
    if (!m) return NULL;
    m->joint[1].a = l1;
    m->link[0].mass = m1; m->link[0].com[0] = l1;
    m->link[1].mass = m2; m->link[1].com[0] = l2;
    m->gravity[0] = 0; m->gravity[1] = -g; m->gravity[2] = 0;
    m->tool_xyz[0] = l2;
    return manip_finalize(m) == MANIP_OK ? m : NULL;
}

static void test_rr(void)
{
    for (int trial = 0; trial < 50; ++trial) {
        const double l1 = urand(0.2, 2), l2 = urand(0.2, 2), m1 = urand(0.5, 5), m2 = urand(0.5, 5), g = 9.81;
        manip_model *m = rr_arm(l1, l2, m1, m2, g);
        check_true("rr model builds", m != NULL);
        if (!m) return;
        double q[2] = {urand(-3, 3), urand(-3, 3)}, qd[2] = {urand(-2, 2), urand(-2, 2)};
        double qdd[2] = {urand(-5, 5), urand(-5, 5)}, tau[2], M[4], V[2], G[2], back[2];
        const double c1 = cos(q[0]), c2 = cos(q[1]), s2 = sin(q[1]), c12 = cos(q[0] + q[1]);
        /* lecture, "Example: A RR Manipulator -7" */
        const double t1 = m2 * l2 * l2 * (qdd[0] + qdd[1]) + m2 * l1 * l2 * c2 * (2 * qdd[0] + qdd[1]) +
                          (m1 + m2) * l1 * l1 * qdd[0] - m2 * l1 * l2 * s2 * qd[1] * qd[1] -
                          2 * m2 * l1 * l2 * s2 * qd[0] * qd[1] + m2 * l2 * g * c12 + (m1 + m2) * l1 * g * c1;
        const double t2 = m2 * l1 * l2 * c2 * qdd[0] + m2 * l1 * l2 * s2 * qd[0] * qd[0] + m2 * l2 * g * c12 +
                          m2 * l2 * l2 * (qdd[0] + qdd[1]);
        check_true("rnea ok", manip_rnea(m, q, qd, qdd, 1.0, tau) == MANIP_OK);
        check_close("tau1", tau[0], t1, 1e-12);
        check_close("tau2", tau[1], t2, 1e-12);
        manip_mass_matrix(m, q, M);
        check_close("M11", M[0], l2 * l2 * m2 + 2 * l1 * l2 * m2 * c2 + l1 * l1 * (m1 + m2), 1e-12);
        check_close("M12", M[1], l2 * l2 * m2 + l1 * l2 * m2 * c2, 1e-12);
        check_close("M21", M[2], M[1], 1e-15);
        check_close("M22", M[3], l2 * l2 * m2, 1e-12);
        manip_coriolis(m, q, qd, V);
        check_close("V1", V[0], -m2 * l1 * l2 * s2 * qd[1] * qd[1] - 2 * m2 * l1 * l2 * s2 * qd[0] * qd[1], 1e-12);
        check_close("V2", V[1], m2 * l1 * l2 * s2 * qd[0] * qd[0], 1e-12);
        manip_gravity(m, q, G);
        check_close("G1", G[0], m2 * l2 * g * c12 + (m1 + m2) * l1 * g * c1, 1e-12);
        check_close("G2", G[1], m2 * l2 * g * c12, 1e-12);
        manip_aba(m, q, qd, tau, back);
        check_close("aba qdd1", back[0], qdd[0], 1e-9);
        check_close("aba qdd2", back[1], qdd[1], 1e-9);
        manip_free(m);
    }
}

/* A random MDH chain of n joints, revolute and prismatic, with armature and full link inertias. */
static manip_model *random_chain(int n)
{
    manip_model *m = manip_create(n, NULL, 0);
    if (!m) return NULL;
    for (int i = 0; i < n; ++i) {
        manip_joint *J = &m->joint[i];
        J->type = i % 3 == 2 ? MANIP_PRISMATIC : MANIP_REVOLUTE;
        J->a = urand(0, 0.5); J->alpha = urand(-2, 2); J->d = urand(0, 0.3); J->theta = urand(-1, 1);
        J->armature = urand(0, 0.05);
        manip_link *L = &m->link[i];
        L->mass = urand(0.5, 3);
        for (int k = 0; k < 3; ++k) L->com[k] = urand(-0.2, 0.2);
        L->inertia[0] = urand(0.03, 0.05); L->inertia[1] = urand(0.03, 0.05); L->inertia[2] = urand(0.03, 0.05);
        for (int k = 3; k < 6; ++k) L->inertia[k] = urand(-0.004, 0.004);
    }
    m->gravity[2] = -9.81;
    return manip_finalize(m) == MANIP_OK ? m : NULL;
}

/* x = A^-1 b for a small dense A (k x k, row stride lda) by Gaussian elimination with partial pivoting. */
static void dense_solve(int k, int lda, const double *A_in, const double *b_in, double *x)
{
    double A[64 * 64], b[64];
    for (int r = 0; r < k; ++r) {
        b[r] = b_in[r];
        for (int c = 0; c < k; ++c) A[r * k + c] = A_in[r * lda + c];
    }
    for (int c = 0; c < k; ++c) {
        int p = c;
        for (int r = c + 1; r < k; ++r) if (fabs(A[r * k + c]) > fabs(A[p * k + c])) p = r;
        for (int j = 0; j < k; ++j) { double t = A[c * k + j]; A[c * k + j] = A[p * k + j]; A[p * k + j] = t; }
        double t = b[c]; b[c] = b[p]; b[p] = t;
        for (int r = c + 1; r < k; ++r) {
            const double f = A[r * k + c] / A[c * k + c];
            for (int j = c; j < k; ++j) A[r * k + j] -= f * A[c * k + j];
            b[r] -= f * b[c];
        }
    }
    for (int r = k - 1; r >= 0; --r) {
        double s = b[r];
        for (int j = r + 1; j < k; ++j) s -= A[r * k + j] * x[j];
        x[r] = s / A[r * k + r];
    }
}

/* manip_aba_response: the change of qdd (and of a locked joint's holding torque) for a change of tau, at the
 * last ABA call's q. References: the RR arm's closed-form M (dqdd = M^-1 dtau; joint 1 locked:
 * dqdd_2 = dtau_2 / M22, dhold_1 = M12 dtau_2 / M22), and on random chains of 2..12 joints,
 * CRBA's M with a dense solve of M_FF, and the difference of two ABA calls (tau and tau + dtau). */
static void test_aba_response(void)
{
    const double l1 = 0.7, l2 = 0.4, m1 = 2.0, m2 = 1.3;
    manip_model *m = rr_arm(l1, l2, m1, m2, 9.81);
    check_true("rr model builds", m != NULL);
    if (!m) return;
    double q[2] = {0.3, -1.1}, qd[2] = {0.5, -2}, tau[2] = {1, 2}, qdd[2], dtau[2] = {0.7, -0.4}, d[2], qf[2];
    int lf[2];
    check_true("no factorization before ABA", manip_aba_response(m, dtau, d, NULL, NULL, NULL) == MANIP_ESTATE &&
               strstr(manip_error(m), "manip_aba"));
    manip_aba(m, q, qd, tau, qdd);
    check_true("response ok", manip_aba_response(m, dtau, d, NULL, qf, lf) == MANIP_OK);
    const double c2 = cos(q[1]), M11 = l2 * l2 * m2 + 2 * l1 * l2 * m2 * c2 + l1 * l1 * (m1 + m2),
                 M12 = l2 * l2 * m2 + l1 * l2 * m2 * c2, M22 = l2 * l2 * m2, det = M11 * M22 - M12 * M12;
    check_close("rr dqdd1 = (M^-1 dtau)_1", d[0], (M22 * dtau[0] - M12 * dtau[1]) / det, 1e-12);
    check_close("rr dqdd2 = (M^-1 dtau)_2", d[1], (M11 * dtau[1] - M12 * dtau[0]) / det, 1e-12);
    check_true("rr factored at q, nothing locked", qf[0] == q[0] && qf[1] == q[1] && !lf[0] && !lf[1]);
    const int locked[2] = {1, 0};
    double hold[2], dhold[2] = {NAN, NAN};
    manip_aba_locked(m, q, qd, tau, locked, qdd, hold);
    check_true("locked response ok", manip_aba_response(m, dtau, d, dhold, NULL, lf) == MANIP_OK);
    check_close("rr locked: dqdd1 = 0", d[0], 0.0, 0.0);
    check_close("rr locked: dqdd2 = dtau2 / M22", d[1], dtau[1] / M22, 1e-12);
    check_close("rr locked: dhold1 = M12 dtau2 / M22", dhold[0], M12 * dtau[1] / M22, 1e-12);
    check_true("rr locked: free joint's dhold untouched, locked set reported", isnan(dhold[1]) && lf[0] && !lf[1]);
    check_true("finalize discards it", manip_finalize(m) == MANIP_OK &&
               manip_aba_response(m, dtau, d, NULL, NULL, NULL) == MANIP_ESTATE);
    manip_free(m);

    for (int n = 2; n <= 12; ++n) {
        manip_model *c = random_chain(n);
        check_true("random chain builds", c != NULL);
        if (!c) return;
        double qc[12], qdc[12], tc[12], dt[12], tp[12], a0[12], a1[12], resp[12], M[144], Mff[144], b[12], x[12];
        double h0[12], h1[12], dh[12];
        int lk[12], fr[12], nf = 0;
        for (int i = 0; i < n; ++i) {
            qc[i] = urand(-2, 2); qdc[i] = urand(-1, 1); tc[i] = urand(-3, 3); dt[i] = urand(-1, 1);
            tp[i] = tc[i] + dt[i];
            lk[i] = n > 3 && rand() % 3 == 0;
            if (!lk[i]) fr[nf++] = i;
        }
        manip_mass_matrix(c, qc, M);
        for (int a = 0; a < nf; ++a) {
            b[a] = dt[fr[a]];
            for (int e = 0; e < nf; ++e) Mff[a * nf + e] = M[fr[a] * n + fr[e]];
        }
        dense_solve(nf, nf, Mff, b, x);
        manip_aba_locked(c, qc, qdc, tp, lk, a1, h1);
        manip_aba_locked(c, qc, qdc, tc, lk, a0, h0); /* the factorization the response uses: at tau */
        check_true("chain response ok", manip_aba_response(c, dt, resp, dh, NULL, NULL) == MANIP_OK);
        for (int a = 0; a < nf; ++a) {
            check_close("chain dqdd = M_FF^-1 dtau_F (CRBA)", resp[fr[a]], x[a], 1e-10);
            check_close("chain dqdd = ABA(tau + dtau) - ABA(tau)", resp[fr[a]], a1[fr[a]] - a0[fr[a]], 1e-9);
        }
        for (int i = 0; i < n; ++i) {
            if (!lk[i]) continue;
            double share = 0.0; /* (M_LF M_FF^-1 dtau_F)_i */
            for (int a = 0; a < nf; ++a) share += M[i * n + fr[a]] * x[a];
            check_close("chain locked: resp 0", resp[i], 0.0, 0.0);
            check_close("chain dhold = M_LF M_FF^-1 dtau_F (CRBA)", dh[i], share, 1e-10);
            check_close("chain dhold = hold(tau + dtau) - hold(tau)", dh[i], h1[i] - h0[i], 1e-9);
        }
        manip_free(c);
    }
}

/* manip_finalize snaps a fixed rotation within 1e-14 of a signed permutation (URDF angles of pi/2, DH twists of
 * -pi/2 and pi) to one exactly, and ABA turns inertias through it by moving entries. Reference: the same chain
 * through ABA's general rotation (is_perm cleared by hand), and the rotation's exact entries. */
static void test_signed_permutations(void)
{
    const double half_pi = 1.5707963267948966, pi = 3.141592653589793;
    manip_model *m = manip_create(6, NULL, 0);
    check_true("chain allocates", m != NULL);
    if (!m) return;
    const double rpy[6][3] = {{0, 0, 0}, {-half_pi, 0, 0}, {half_pi, 0, 0}, {half_pi, 0, half_pi}, {pi, 0, 0},
                              {0.3, 0, 0}};
    for (int i = 0; i < 6; ++i) {
        manip_joint *J = &m->joint[i];
        J->frame = MANIP_URDF;
        J->type = i == 4 ? MANIP_PRISMATIC : MANIP_REVOLUTE;
        for (int k = 0; k < 3; ++k) J->rpy[k] = rpy[i][k];
        J->xyz[0] = 0.1 * i; J->xyz[2] = 0.2;
        J->axis[2] = 1;
        manip_link *L = &m->link[i];
        L->mass = 1.0 + i;
        L->com[0] = 0.05; L->com[1] = -0.02 * i; L->com[2] = 0.1;
        L->inertia[0] = 0.04; L->inertia[1] = 0.05; L->inertia[2] = 0.03; L->inertia[3] = 0.002; L->inertia[5] = -0.001;
    }
    check_true("chain finalizes", manip_finalize(m) == MANIP_OK);
    const manip_body *b1 = &m->body[1];
    check_true("rpy (-pi/2, 0, 0) is a signed permutation, exactly", b1->is_perm && b1->Rx[0] == 1.0 &&
               b1->Rx[4] == 0.0 && b1->Rx[5] == 1.0 && b1->Rx[7] == -1.0 && b1->Rx[8] == 0.0);
    check_true("rpy (0.3, 0, 0) is not", !m->body[5].is_perm);
    int perms = 0;
    for (int i = 0; i < 6; ++i) perms += m->body[i].is_perm;
    check_true("five of the six are", perms == 5);
    double q[6], qd[6], tau[6], fast[6], general[6];
    for (int i = 0; i < 6; ++i) { q[i] = urand(-2, 2); qd[i] = urand(-1, 1); tau[i] = urand(-3, 3); }
    manip_aba(m, q, qd, tau, fast);
    for (int i = 0; i < 6; ++i) m->body[i].is_perm = 0;
    manip_aba(m, q, qd, tau, general);
    for (int i = 0; i < 6; ++i) check_close("ABA through the permutations = through R", fast[i], general[i], 1e-13);
    manip_free(m);
}

static void test_errors(void)
{
    char msg[MANIP_MSG_LEN];
    check_true("n = 0 refused", manip_create(0, msg, sizeof msg) == NULL && strstr(msg, "out of range"));
    check_true("n = 257 refused", manip_create(257, msg, sizeof msg) == NULL);
    manip_model *m = manip_create(2, NULL, 0);
    double q[2] = {0, 0}, tau[2];
    check_true("unfinalized refused", manip_gravity(m, q, tau) == MANIP_ESTATE);
    m->link[1].mass = -1.0;
    check_true("negative mass refused", manip_finalize(m) == MANIP_EINVAL && strstr(manip_error(m), "link[2].mass"));
    m->link[1].mass = 1.0;
    m->link[0].inertia[0] = 1; m->link[0].inertia[1] = 1; m->link[0].inertia[2] = 3;
    check_true("triangle inequality", manip_finalize(m) == MANIP_EINVAL && strstr(manip_error(m), "triangle"));
    m->link[0].inertia[2] = 1;
    m->joint[0].frame = MANIP_URDF;
    m->joint[0].axis[2] = 0;
    check_true("zero axis", manip_finalize(m) == MANIP_EINVAL && strstr(manip_error(m), "axis"));
    m->joint[0].axis[2] = 1;
    m->gravity[1] = NAN;
    check_true("NaN gravity", manip_finalize(m) == MANIP_EINVAL);
    m->gravity[1] = 0;
    check_true("valid again", manip_finalize(m) == MANIP_OK);
    q[0] = INFINITY;
    check_true("Inf q refused", manip_gravity(m, q, tau) == MANIP_EINVAL && strstr(manip_error(m), "q[1]"));
    manip_free(m);
}

/* ABA checks q, qd and tau only where its result is not finite: every NaN or infinity still gets its precise
 * refusal, a locked joint's torque too (it reaches only that joint's holding torque), and nothing is left
 * factored. A finite state whose recursion overflows is refused as such. */
static void test_aba_nonfinite_inputs(void)
{
    manip_model *m = rr_arm(0.7, 0.4, 2.0, 1.3, 9.81);
    check_true("rr model builds", m != NULL);
    if (!m) return;
    const char *names[3] = {"q", "qd", "tau"};
    const double bad[3] = {NAN, INFINITY, -INFINITY};
    const int locked[2] = {1, 0};
    for (int which = 0; which < 3; ++which)
        for (int b = 0; b < 3; ++b)
            for (int joint = 0; joint < 2; ++joint)
                for (int lock = 0; lock < 2; ++lock) {
                    double x[3][2] = {{0.3, -1.1}, {0.5, -2.0}, {1.0, 2.0}}, qdd[2], hold[2], d[2], dt[2] = {1, 1};
                    x[which][joint] = bad[b];
                    char want[16];
                    snprintf(want, sizeof want, "%s[%d]", names[which], joint + 1);
                    const int rc = lock ? manip_aba_locked(m, x[0], x[1], x[2], locked, qdd, hold)
                                        : manip_aba(m, x[0], x[1], x[2], qdd);
                    check_true(want, rc == MANIP_EINVAL && strstr(manip_error(m), want) &&
                                     strstr(manip_error(m), "is not finite") &&
                                     manip_aba_response(m, dt, d, NULL, NULL, NULL) == MANIP_ESTATE);
                }
    double q[2] = {0.3, -1.1}, qd[2] = {1e200, 1e200}, tau[2] = {0, 0}, qdd[2];
    check_true("overflow refused as singular or overflowing", manip_aba(m, q, qd, tau, qdd) == MANIP_ESINGULAR &&
               strstr(manip_error(m), "overflow"));
    manip_free(m);
}

int main(void)
{
    srand(12345);
    test_rr();
    test_aba_response();
    test_aba_nonfinite_inputs();
    test_signed_permutations();
    test_errors();
    printf("%d passed, %d failed\n", checks - failures, failures);
    return failures ? 1 : 0;
}
