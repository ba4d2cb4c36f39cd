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

int main(void)
{
    srand(12345);
    test_rr();
    test_errors();
    printf("%d passed, %d failed\n", checks - failures, failures);
    return failures ? 1 : 0;
}
