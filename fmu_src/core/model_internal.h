/*
 * model_internal.h: shared between the core's algorithm files, not installed.
 */
#ifndef MANIP_MODEL_INTERNAL_H
#define MANIP_MODEL_INTERNAL_H

#include "manip.h"
#include "spatial.h"

/* Scratch layout of m->work (doubles):
 *   [0, K n)             per-body kinematics and Newton-Euler (kinematics.c, rnea.c, crba.c)
 *   [K n, (K+A) n)       articulated-body quantities (aba.c)
 *   [(K+A) n, +S(n))     matrices: M and friends (fd_cholesky.c, cartesian.c, friction.c)
 * Routines in one region may call routines of a lower region, never the reverse. */
#define MANIP_WORK_K 48
#define MANIP_WORK_A 96
#define MANIP_WORK_S(n) ((size_t)(n) * (size_t)(n) * 6 + (size_t)(n) * 32)

static inline double *work_K(manip_model *m) { return m->work; }
static inline double *work_A(manip_model *m) { return m->work + (size_t)MANIP_WORK_K * (size_t)m->n; }
static inline double *work_S(manip_model *m) { return m->work + (size_t)(MANIP_WORK_K + MANIP_WORK_A) * (size_t)m->n; }

int manip_fail(manip_model *m, int status, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;
/* Finalized, and every x[0..count) finite (x may be NULL). */
int manip_check_ready(manip_model *m, const double *x, int count, const char *what);
void manip_inertia_matrix(const double *in6, double *I);
/* aba.c: the last call's factorization no longer holds (the bodies changed). */
void manip_aba_forget(manip_model *m);
void manip_joint_pre_post(const manip_joint *J, double *Rpre, double *ppre, double *Rpost, double *ppost);

/* ^{i-1}R_i and ^{i-1}P_i of body i at joint value q (Craig's notation). */
/* The same, and cs = (cos, sin) of the joint's turn about z (prismatic: (1, 0)): R = Rx Rz(q). */
static inline void body_local_cs(const manip_body *b, double q, double *R, double *P, double *cs)
{
    if (b->type == MANIP_REVOLUTE) {
        double s, c;
#if defined(__GNUC__) && !defined(__clang__) && defined(_GNU_SOURCE)
        sincos(q, &s, &c);
#else
        s = sin(q); c = cos(q);
#endif
        m3_mul_rotz(R, b->Rx, c, s);
        v3_copy(P, b->px);
        cs[0] = c;
        cs[1] = s;
    } else {
        memcpy(R, b->Rx, 9 * sizeof(double));
        P[0] = b->px[0] + b->Rx[2] * q;
        P[1] = b->px[1] + b->Rx[5] * q;
        P[2] = b->px[2] + b->Rx[8] * q;
        cs[0] = 1.0;
        cs[1] = 0.0;
    }
}

static inline void body_local(const manip_body *b, double q, double *R, double *P)
{
    double cs[2];
    body_local_cs(b, q, R, P, cs);
}

/* rnea_derivatives.c's stages, on work_K: the outward pass at (q, qd, qdd) (qdd NULL: 0); from the pass at
 * qdd = 0, the mass matrix M (n x n, armature included) and h = V + G (n); adding qdd to that pass; and the inward
 * pass, dtau/dq and dtau/dqd (n x n, row-major; either may be NULL). manip_rnea_derivatives = outward + inward. */
void manip_rnea_derivatives_outward(manip_model *m, const double *q, const double *qd, const double *qdd);
void manip_rnea_derivatives_mass_bias(manip_model *m, double *M, double *h);
void manip_rnea_derivatives_accelerate(manip_model *m, const double *qdd);
void manip_rnea_derivatives_inward(manip_model *m, double *dtau_dq, double *dtau_dqd);

/* A joint's friction torque while it moves under model `kind` (manip_friction_model; stick-slip: in the
 * sliding mode dir). */
static inline double manip_free_friction(const manip_friction *f, int kind, double qd, double dir)
{
    switch (kind) {
    case MANIP_FRICTION_NONE: return 0.0;
    case MANIP_FRICTION_SMOOTH: return manip_friction_smooth(f, qd);
    default: return manip_friction_mode(f, qd, dir);
    }
}

/* World pose of every body frame: Rw[9 i], pw[3 i]. */
void manip_body_poses(manip_model *m, const double *q, double *Rw, double *pw);

#endif
