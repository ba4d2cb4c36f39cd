/*
 * spatial.h: fixed-size 3-vector and 3x3 helpers for the kernels.
 * Row-major 3x3 matrices; everything inline, nothing allocated.
 */
#ifndef MANIP_SPATIAL_H
#define MANIP_SPATIAL_H

#include <math.h>
#include <string.h>

static inline void v3_set(double *r, double x, double y, double z) { r[0] = x; r[1] = y; r[2] = z; }
static inline void v3_copy(double *r, const double *a) { r[0] = a[0]; r[1] = a[1]; r[2] = a[2]; }
static inline void v3_add(double *r, const double *a, const double *b)
{ r[0] = a[0] + b[0]; r[1] = a[1] + b[1]; r[2] = a[2] + b[2]; }
static inline void v3_sub(double *r, const double *a, const double *b)
{ r[0] = a[0] - b[0]; r[1] = a[1] - b[1]; r[2] = a[2] - b[2]; }
static inline void v3_scale(double *r, const double *a, double s) { r[0] = a[0] * s; r[1] = a[1] * s; r[2] = a[2] * s; }
static inline double v3_dot(const double *a, const double *b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
static inline void v3_cross(double *r, const double *a, const double *b)
{
    const double x = a[1] * b[2] - a[2] * b[1];
    const double y = a[2] * b[0] - a[0] * b[2];
    const double z = a[0] * b[1] - a[1] * b[0];
    r[0] = x; r[1] = y; r[2] = z;
}
/* r += a x b */
static inline void v3_cross_add(double *r, const double *a, const double *b)
{
    r[0] += a[1] * b[2] - a[2] * b[1];
    r[1] += a[2] * b[0] - a[0] * b[2];
    r[2] += a[0] * b[1] - a[1] * b[0];
}

/* r = R a */
static inline void m3_mul_v(double *r, const double *R, const double *a)
{
    const double x = R[0] * a[0] + R[1] * a[1] + R[2] * a[2];
    const double y = R[3] * a[0] + R[4] * a[1] + R[5] * a[2];
    const double z = R[6] * a[0] + R[7] * a[1] + R[8] * a[2];
    r[0] = x; r[1] = y; r[2] = z;
}
/* r = R^T a */
static inline void m3t_mul_v(double *r, const double *R, const double *a)
{
    const double x = R[0] * a[0] + R[3] * a[1] + R[6] * a[2];
    const double y = R[1] * a[0] + R[4] * a[1] + R[7] * a[2];
    const double z = R[2] * a[0] + R[5] * a[1] + R[8] * a[2];
    r[0] = x; r[1] = y; r[2] = z;
}
/* C = A B (C may not alias A or B) */
static inline void m3_mul(double *C, const double *A, const double *B)
{
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            C[3 * i + j] = A[3 * i] * B[j] + A[3 * i + 1] * B[3 + j] + A[3 * i + 2] * B[6 + j];
}
/* C = A^T B */
static inline void m3t_mul(double *C, const double *A, const double *B)
{
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            C[3 * i + j] = A[i] * B[j] + A[3 + i] * B[3 + j] + A[6 + i] * B[6 + j];
}
/* C = A B^T */
static inline void m3_mul_t(double *C, const double *A, const double *B)
{
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            C[3 * i + j] = A[3 * i] * B[3 * j] + A[3 * i + 1] * B[3 * j + 1] + A[3 * i + 2] * B[3 * j + 2];
}
static inline void m3_identity(double *R) { memset(R, 0, 9 * sizeof(double)); R[0] = R[4] = R[8] = 1.0; }
static inline void m3_transpose(double *T, const double *R)
{
    T[0] = R[0]; T[1] = R[3]; T[2] = R[6];
    T[3] = R[1]; T[4] = R[4]; T[5] = R[7];
    T[6] = R[2]; T[7] = R[5]; T[8] = R[8];
}
/* R <- R Rz(c, s): rotate the columns about the local z axis. */
static inline void m3_mul_rotz(double *Rq, const double *R, double c, double s)
{
    for (int i = 0; i < 3; ++i) {
        const double x = R[3 * i], y = R[3 * i + 1];
        Rq[3 * i] = c * x + s * y;
        Rq[3 * i + 1] = -s * x + c * y;
        Rq[3 * i + 2] = R[3 * i + 2];
    }
}
/* Elementary rotations. */
static inline void m3_rotx(double *R, double a)
{
    const double c = cos(a), s = sin(a);
    R[0] = 1; R[1] = 0; R[2] = 0; R[3] = 0; R[4] = c; R[5] = -s; R[6] = 0; R[7] = s; R[8] = c;
}
static inline void m3_rotz(double *R, double a)
{
    const double c = cos(a), s = sin(a);
    R[0] = c; R[1] = -s; R[2] = 0; R[3] = s; R[4] = c; R[5] = 0; R[6] = 0; R[7] = 0; R[8] = 1;
}
/* URDF rpy: R = Rz(yaw) Ry(pitch) Rx(roll). */
static inline void m3_rpy(double *R, const double *rpy)
{
    const double cr = cos(rpy[0]), sr = sin(rpy[0]);
    const double cp = cos(rpy[1]), sp = sin(rpy[1]);
    const double cy = cos(rpy[2]), sy = sin(rpy[2]);
    R[0] = cy * cp; R[1] = cy * sp * sr - sy * cr; R[2] = cy * sp * cr + sy * sr;
    R[3] = sy * cp; R[4] = sy * sp * sr + cy * cr; R[5] = sy * sp * cr - cy * sr;
    R[6] = -sp;     R[7] = cp * sr;                R[8] = cp * cr;
}

/* Rigid transforms (R, p): compose (R1,p1)(R2,p2) = (R1 R2, R1 p2 + p1). */
static inline void tf_compose(double *R, double *p, const double *R1, const double *p1,
                              const double *R2, const double *p2)
{
    double t[3];
    m3_mul(R, R1, R2);
    m3_mul_v(t, R1, p2);
    v3_add(p, t, p1);
}

/* Inertia I (3x3) rotated into another frame: out = R I R^T. */
static inline void m3_congruence(double *out, const double *R, const double *I)
{
    double t[9];
    m3_mul(t, R, I);
    m3_mul_t(out, t, R);
}

#endif
