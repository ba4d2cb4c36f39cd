/*
 * model.c: allocation, parameter validation and the internal body frames.
 *
 * Every joint convention is reduced to one internal form. Joint i's user
 * frame (the DH, MDH or URDF frame in which its link's inertia is given) is
 *     A_i(q) = Pre_i * Motion_z(q) * Post_i,
 * with the joint moving about / along the local z axis of the "body" frame
 * B_i = Pre_i * Motion_z(q). Then ^{B_{i-1}}T_{B_i} = Post_{i-1} Pre_i Motion_z(q),
 * which is exactly the structure of Craig's recursions (^iR_{i+1}, ^iP_{i+1}).
 *   DH   (thesis 2.3/2.4): Pre = Rz(theta) Tz(d),              Post = Tx(a) Rx(alpha)
 *   MDH  (Craig):          Pre = Rx(alpha) Tx(a) Rz(theta) Tz(d), Post = I
 *   URDF:                  Pre = Trans(xyz) Rot(rpy) R_a,      Post = R_a^T, R_a z = axis
 */
#include "c_locale.h"
#include "manip.h"
#include "model_internal.h"
#include "spatial.h"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

int manip_fail(manip_model *m, int status, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    manip_vsnprintf_c(m->error, sizeof m->error, fmt, ap); /* "mass = 0.5" in any host locale */
    va_end(ap);
    return status;
}

const char *manip_error(const manip_model *m) { return m ? m->error : "no model"; }

static size_t work_size(int n)
{
    return (size_t)(MANIP_WORK_K + MANIP_WORK_A) * (size_t)n + MANIP_WORK_S(n) + 64;
}

manip_model *manip_create(int n, char *msg, size_t msglen)
{
    if (n < 1 || n > MANIP_MAX_DOF) {
        if (msg && msglen) snprintf(msg, msglen, "number of joints n = %d is out of range 1..%d", n, MANIP_MAX_DOF);
        return NULL;
    }
    manip_model *m = calloc(1, sizeof *m);
    if (!m) goto oom;
    m->n = n;
    m->joint = calloc((size_t)n, sizeof *m->joint);
    m->link = calloc((size_t)n, sizeof *m->link);
    m->eff_link = calloc((size_t)n, sizeof *m->eff_link);
    m->body = calloc((size_t)n, sizeof *m->body);
    m->work_len = work_size(n);
    m->work = calloc(m->work_len, sizeof(double));
    if (!m->joint || !m->link || !m->eff_link || !m->body || !m->work) goto oom;
    for (int i = 0; i < n; ++i) {
        m->joint[i].type = MANIP_REVOLUTE;
        m->joint[i].frame = MANIP_MDH;
        m->joint[i].axis[2] = 1.0;
        m->joint[i].friction.smooth_velocity = 1e-3;
        m->joint[i].lower = -INFINITY; /* no stops, no effort limit */
        m->joint[i].upper = INFINITY;
        m->joint[i].effort_limit = INFINITY;
        m->link[i].mass = 1.0;
    }
    m->gravity[2] = -9.81;
    return m;
oom:
    manip_free(m);
    if (msg && msglen) snprintf(msg, msglen, "out of memory allocating a model with n = %d joints", n);
    return NULL;
}

void manip_free(manip_model *m)
{
    if (!m) return;
    free(m->joint);
    free(m->link);
    free(m->eff_link);
    free(m->body);
    free(m->work);
    free(m);
}

manip_model *manip_clone(const manip_model *src)
{
    if (!src) return NULL;
    manip_model *m = manip_create(src->n, NULL, 0);
    if (!m) return NULL;
    const size_t n = (size_t)src->n;
    manip_joint *j = m->joint; manip_link *l = m->link, *e = m->eff_link;
    manip_body *b = m->body; double *w = m->work;
    *m = *src;
    m->joint = j; m->link = l; m->eff_link = e; m->body = b; m->work = w;
    memcpy(j, src->joint, n * sizeof *j);
    memcpy(l, src->link, n * sizeof *l);
    memcpy(e, src->eff_link, n * sizeof *e);
    memcpy(b, src->body, n * sizeof *b);
    return m;
}

/* ---- validation --------------------------------------------------------- */

static int finite3(const double *v) { return isfinite(v[0]) && isfinite(v[1]) && isfinite(v[2]); }

/* Eigenvalues of a symmetric 3x3 matrix (trigonometric method), ascending. */
static void sym3_eigenvalues(const double *A, double *lam)
{
    const double p1 = A[1] * A[1] + A[2] * A[2] + A[5] * A[5];
    const double q = (A[0] + A[4] + A[8]) / 3.0;
    if (p1 == 0.0) {
        lam[0] = A[0]; lam[1] = A[4]; lam[2] = A[8];
    } else {
        const double p2 = (A[0] - q) * (A[0] - q) + (A[4] - q) * (A[4] - q) + (A[8] - q) * (A[8] - q) + 2.0 * p1;
        const double p = sqrt(p2 / 6.0);
        double B[9];
        for (int k = 0; k < 9; ++k) B[k] = (A[k] - ((k % 4 == 0) ? q : 0.0)) / p;
        const double detB = B[0] * (B[4] * B[8] - B[5] * B[7]) - B[1] * (B[3] * B[8] - B[5] * B[6]) +
                            B[2] * (B[3] * B[7] - B[4] * B[6]);
        double r = detB / 2.0;
        const double phi = r <= -1.0 ? M_PI / 3.0 : (r >= 1.0 ? 0.0 : acos(r) / 3.0);
        lam[2] = q + 2.0 * p * cos(phi);
        lam[0] = q + 2.0 * p * cos(phi + 2.0 * M_PI / 3.0);
        lam[1] = 3.0 * q - lam[0] - lam[2];
    }
    for (int a = 0; a < 2; ++a)
        for (int b = a + 1; b < 3; ++b)
            if (lam[b] < lam[a]) { const double t = lam[a]; lam[a] = lam[b]; lam[b] = t; }
}

void manip_inertia_matrix(const double *in6, double *I)
{
    I[0] = in6[0]; I[1] = in6[3]; I[2] = in6[4];
    I[3] = in6[3]; I[4] = in6[1]; I[5] = in6[5];
    I[6] = in6[4]; I[7] = in6[5]; I[8] = in6[2];
}

static int check_link(manip_model *m, int i, const manip_link *L, const char *what)
{
    const int k = i + 1;
    if (!isfinite(L->mass)) return manip_fail(m, MANIP_EINVAL, "%s[%d].mass is not finite", what, k);
    if (!(L->mass > 0.0)) return manip_fail(m, MANIP_EINVAL, "%s[%d].mass = %g: must be > 0", what, k, L->mass);
    for (int c = 0; c < 3; ++c)
        if (!isfinite(L->com[c])) return manip_fail(m, MANIP_EINVAL, "%s[%d].com[%d] is not finite", what, k, c + 1);
    for (int c = 0; c < 6; ++c)
        if (!isfinite(L->inertia[c]))
            return manip_fail(m, MANIP_EINVAL, "%s[%d].inertia[%d] is not finite", what, k, c + 1);
    double I[9], lam[3];
    manip_inertia_matrix(L->inertia, I);
    sym3_eigenvalues(I, lam);
    const double tr = lam[0] + lam[1] + lam[2];
    const double tol = 1e-9 * (fabs(tr) + 1e-300);
    if (lam[0] < -tol)
        return manip_fail(m, MANIP_EINVAL,
                          "%s[%d].inertia is not positive semi-definite (principal moment %g < 0)", what, k, lam[0]);
    if (lam[2] > lam[0] + lam[1] + tol)
        return manip_fail(m, MANIP_EINVAL,
                          "%s[%d].inertia breaks the triangle inequality (principal moments %g + %g < %g)", what, k,
                          lam[0], lam[1], lam[2]);
    return MANIP_OK;
}

static int check_joint(manip_model *m, int i)
{
    const manip_joint *J = &m->joint[i];
    const int k = i + 1;
    if (J->type != MANIP_REVOLUTE && J->type != MANIP_PRISMATIC)
        return manip_fail(m, MANIP_EINVAL, "joint[%d].type = %d: must be 0 (revolute) or 1 (prismatic)", k, J->type);
    if (J->frame != MANIP_DH && J->frame != MANIP_MDH && J->frame != MANIP_URDF)
        return manip_fail(m, MANIP_EINVAL, "joint[%d].frame = %d: must be 0 (DH), 1 (MDH) or 2 (URDF)", k, J->frame);
    const double dh[4] = {J->a, J->alpha, J->d, J->theta};
    static const char *dhname[4] = {"a", "alpha", "d", "theta"};
    for (int c = 0; c < 4; ++c)
        if (!isfinite(dh[c])) return manip_fail(m, MANIP_EINVAL, "joint[%d].%s is not finite", k, dhname[c]);
    if (!finite3(J->xyz)) return manip_fail(m, MANIP_EINVAL, "joint[%d].xyz is not finite", k);
    if (!finite3(J->rpy)) return manip_fail(m, MANIP_EINVAL, "joint[%d].rpy is not finite", k);
    if (!finite3(J->axis)) return manip_fail(m, MANIP_EINVAL, "joint[%d].axis is not finite", k);
    if (J->frame == MANIP_URDF && sqrt(v3_dot(J->axis, J->axis)) < 1e-12)
        return manip_fail(m, MANIP_EINVAL, "joint[%d].axis is the zero vector", k);
    if (!isfinite(J->armature) || J->armature < 0.0)
        return manip_fail(m, MANIP_EINVAL, "joint[%d].armature = %g: must be finite and >= 0", k, J->armature);
    const manip_friction *f = &J->friction;
    const double fr[5] = {f->viscous, f->coulomb, f->static_, f->stribeck_velocity, f->smooth_velocity};
    static const char *frname[5] = {"viscous", "coulomb", "static", "stribeck_velocity", "smooth_velocity"};
    for (int c = 0; c < 5; ++c) {
        if (!isfinite(fr[c])) return manip_fail(m, MANIP_EINVAL, "joint[%d].%s is not finite", k, frname[c]);
        if (fr[c] < 0.0) return manip_fail(m, MANIP_EINVAL, "joint[%d].%s = %g: must be >= 0", k, frname[c], fr[c]);
    }
    if (f->static_ < f->coulomb)
        return manip_fail(m, MANIP_EINVAL, "joint[%d].static = %g is below joint[%d].coulomb = %g", k, f->static_, k,
                          f->coulomb);
    if (!(f->smooth_velocity > 0.0))
        return manip_fail(m, MANIP_EINVAL, "joint[%d].smooth_velocity = %g: must be > 0", k, f->smooth_velocity);
    /* stops: -inf <= lower <= upper <= inf, neither NaN, neither on the wrong infinity */
    if (isnan(J->lower)) return manip_fail(m, MANIP_EINVAL, "joint[%d].lower is NaN (-inf: no lower stop)", k);
    if (isnan(J->upper)) return manip_fail(m, MANIP_EINVAL, "joint[%d].upper is NaN (+inf: no upper stop)", k);
    if (J->lower == INFINITY) return manip_fail(m, MANIP_EINVAL, "joint[%d].lower = +inf: no position is allowed", k);
    if (J->upper == -INFINITY) return manip_fail(m, MANIP_EINVAL, "joint[%d].upper = -inf: no position is allowed", k);
    if (J->lower > J->upper)
        return manip_fail(m, MANIP_EINVAL, "joint[%d].lower = %g > joint[%d].upper = %g", k, J->lower, k, J->upper);
    if (!(J->restitution >= 0.0 && J->restitution <= 1.0))
        return manip_fail(m, MANIP_EINVAL, "joint[%d].restitution = %g: must be in [0, 1]", k, J->restitution);
    if (!(J->effort_limit >= 0.0))
        return manip_fail(m, MANIP_EINVAL, "joint[%d].effort_limit = %g: must be >= 0 (0 or +inf: no limit)", k,
                          J->effort_limit);
    return MANIP_OK;
}

/* ---- frames --------------------------------------------------------------- */

/* R_a with R_a z = u (unit): the rotation about z x u by angle acos(u_z). */
static void align_z_to(double *R, const double *u)
{
    const double c = u[2];
    const double kx = -u[1], ky = u[0]; /* z x u */
    const double s = sqrt(kx * kx + ky * ky);
    if (s < 1e-15) {
        m3_identity(R);
        if (c < 0) { R[4] = -1.0; R[8] = -1.0; } /* Rx(pi) */
        return;
    }
    const double x = kx / s, y = ky / s, v = 1.0 - c;
    R[0] = c + x * x * v; R[1] = x * y * v;     R[2] = y * s;
    R[3] = x * y * v;     R[4] = c + y * y * v; R[5] = -x * s;
    R[6] = -y * s;        R[7] = x * s;         R[8] = c;
}

void manip_joint_pre_post(const manip_joint *J, double *Rpre, double *ppre, double *Rpost, double *ppost)
{
    double Ra[9], Rb[9];
    switch (J->frame) {
    case MANIP_DH:
        m3_rotz(Rpre, J->theta);
        v3_set(ppre, 0, 0, J->d);
        m3_rotx(Rpost, J->alpha);
        v3_set(ppost, J->a, 0, 0);
        break;
    case MANIP_MDH:
        m3_rotx(Ra, J->alpha);
        m3_rotz(Rb, J->theta);
        m3_mul(Rpre, Ra, Rb);
        v3_set(ppre, J->a, -sin(J->alpha) * J->d, cos(J->alpha) * J->d);
        m3_identity(Rpost);
        v3_set(ppost, 0, 0, 0);
        break;
    default: { /* MANIP_URDF */
        double u[3];
        v3_scale(u, J->axis, 1.0 / sqrt(v3_dot(J->axis, J->axis)));
        align_z_to(Ra, u);
        m3_rpy(Rb, J->rpy);
        m3_mul(Rpre, Rb, Ra);
        v3_copy(ppre, J->xyz);
        m3_transpose(Rpost, Ra);
        v3_set(ppost, 0, 0, 0);
    }
    }
}

/* Link with the payload point mass merged (both in user frame n). */
static void merge_point_mass(manip_link *L, double mp, const double *pp)
{
    const double m0 = L->mass, mt = m0 + mp;
    double c[3], d0[3], dp[3];
    for (int k = 0; k < 3; ++k) c[k] = (m0 * L->com[k] + mp * pp[k]) / mt;
    v3_sub(d0, L->com, c);
    v3_sub(dp, pp, c);
    /* parallel axis (lecture): ^A I = ^C I + m (Pc^T Pc 1 - Pc Pc^T), tensor entries */
    const double a0 = v3_dot(d0, d0), ap = v3_dot(dp, dp);
    L->inertia[0] += m0 * (a0 - d0[0] * d0[0]) + mp * (ap - dp[0] * dp[0]);
    L->inertia[1] += m0 * (a0 - d0[1] * d0[1]) + mp * (ap - dp[1] * dp[1]);
    L->inertia[2] += m0 * (a0 - d0[2] * d0[2]) + mp * (ap - dp[2] * dp[2]);
    L->inertia[3] += -m0 * d0[0] * d0[1] - mp * dp[0] * dp[1];
    L->inertia[4] += -m0 * d0[0] * d0[2] - mp * dp[0] * dp[2];
    L->inertia[5] += -m0 * d0[1] * d0[2] - mp * dp[1] * dp[2];
    L->mass = mt;
    v3_copy(L->com, c);
}

/* Rx within 1e-14 of a signed permutation (cos(pi/2) is 6e-17 in doubles) becomes one exactly, and aba.c turns
 * inertias through it by moving entries. Any other Rx is left as it is. */
static void snap_permutation(manip_body *b)
{
    const double tol = 1e-14;
    int used[3] = {0, 0, 0};
    b->is_perm = 0;
    for (int i = 0; i < 3; ++i) {
        int col = -1;
        for (int j = 0; j < 3; ++j) {
            const double x = fabs(b->Rx[3 * i + j]);
            if (fabs(x - 1.0) <= tol) {
                if (col >= 0) return;
                col = j;
            }
            else if (x > tol) return;
        }
        if (col < 0 || used[col]++) return;
        b->perm[i] = col;
        b->perm_sign[i] = b->Rx[3 * i + col] > 0.0 ? 1.0 : -1.0;
    }
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) b->Rx[3 * i + j] = j == b->perm[i] ? b->perm_sign[i] : 0.0;
    b->is_perm = 1;
}

int manip_finalize(manip_model *m)
{
    if (!m) return MANIP_EINVAL;
    m->finalized = 0;
    manip_aba_forget(m);
    m->error[0] = '\0';
    const int n = m->n;
    if (!finite3(m->gravity)) return manip_fail(m, MANIP_EINVAL, "gravity is not finite");
    if (!finite3(m->tool_xyz) || !finite3(m->tool_rpy)) return manip_fail(m, MANIP_EINVAL, "tool frame is not finite");
    if (!isfinite(m->payload_mass) || m->payload_mass < 0.0)
        return manip_fail(m, MANIP_EINVAL, "payload_mass = %g: must be finite and >= 0", m->payload_mass);
    if (!finite3(m->payload_com)) return manip_fail(m, MANIP_EINVAL, "payload_com is not finite");
    for (int i = 0; i < n; ++i) {
        int rc = check_joint(m, i);
        if (rc) return rc;
        rc = check_link(m, i, &m->link[i], "link");
        if (rc) return rc;
        m->eff_link[i] = m->link[i];
    }
    /* tool frame in user frame n, payload merged into link n */
    double Rtu[9], ptu[3];
    m3_rpy(Rtu, m->tool_rpy);
    v3_copy(ptu, m->tool_xyz);
    if (m->payload_mass > 0.0) {
        double pp[3];
        m3_mul_v(pp, Rtu, m->payload_com);
        v3_add(pp, pp, ptu);
        merge_point_mass(&m->eff_link[n - 1], m->payload_mass, pp);
    }

    double Rpost_prev[9], ppost_prev[3];
    m3_identity(Rpost_prev);
    v3_set(ppost_prev, 0, 0, 0);
    for (int i = 0; i < n; ++i) {
        manip_body *b = &m->body[i];
        const manip_joint *J = &m->joint[i];
        const manip_link *L = &m->eff_link[i];
        double Rpre[9], ppre[3];
        manip_joint_pre_post(J, Rpre, ppre, b->Rpost, b->ppost);
        tf_compose(b->Rx, b->px, Rpost_prev, ppost_prev, Rpre, ppre);
        snap_permutation(b);
        b->type = J->type;
        b->armature = J->armature;
        /* link parameters from user frame i into body frame B_i = A_i Post_i^-1 */
        double I[9];
        manip_inertia_matrix(L->inertia, I);
        m3_congruence(b->Ic, b->Rpost, I);
        m3_mul_v(b->com, b->Rpost, L->com);
        v3_add(b->com, b->com, b->ppost);
        b->mass = L->mass;
        v3_scale(b->mcom, b->com, b->mass);
        const double cc = v3_dot(b->com, b->com);
        for (int r = 0; r < 3; ++r)
            for (int k = 0; k < 3; ++k)
                b->IO[3 * r + k] = b->Ic[3 * r + k] + b->mass * ((r == k ? cc : 0.0) - b->com[r] * b->com[k]);
        memcpy(Rpost_prev, b->Rpost, sizeof Rpost_prev);
        v3_copy(ppost_prev, b->ppost);
    }
    /* tool in body frame n: Post_n * Tool */
    tf_compose(m->Rtool, m->ptool, Rpost_prev, ppost_prev, Rtu, ptu);
    m->finalized = 1;
    return MANIP_OK;
}

int manip_check_ready(manip_model *m, const double *x, int count, const char *what)
{
    if (!m->finalized) return manip_fail(m, MANIP_ESTATE, "model is not finalized (call manip_finalize first)");
    if (x)
        for (int i = 0; i < count; ++i)
            if (!isfinite(x[i])) return manip_fail(m, MANIP_EINVAL, "%s[%d] is not finite", what, i + 1);
    return MANIP_OK;
}
