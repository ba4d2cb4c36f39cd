/*
 * lagrange.c: the thesis' Lagrangian trace formula (eq. 2.39), an
 * independent O(n^4) reference for M, V and G:
 *   D_ij  = sum_{p >= max(i,j)}   tr( dT_p/dq_j          J_p  dT_p^T/dq_i )  (+ armature_i delta_ij)
 *   D_ijk = sum_{p >= max(i,j,k)} tr( d2T_p/dq_j dq_k     J_p  dT_p^T/dq_i )
 *   D_i   = sum_{p >= i}  - m_p g^T (dT_p/dq_i) r_p
 * with T_p = A_1 ... A_p built literally from 4x4 products (eq. 2.7), the
 * derivative taken on one factor: dT_p/dq_j = A_1..A_{j-1} (dA_j/dq_j) A_{j+1}..A_p,
 * and J_p the 4x4 pseudo-inertia of eq. 2.21, J = int r r^T dm in frame p.
 */
#include "model_internal.h"

#include <stdlib.h>

static void mat4_mul(double *C, const double *A, const double *B)
{
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) {
            double s = 0.0;
            for (int k = 0; k < 4; ++k) s += A[4 * i + k] * B[4 * k + j];
            C[4 * i + j] = s;
        }
}

static void mat4_identity(double *A)
{
    memset(A, 0, 16 * sizeof(double));
    A[0] = A[5] = A[10] = A[15] = 1.0;
}

static void mat4_from(double *T, const double *R, const double *p)
{
    for (int r = 0; r < 3; ++r) {
        T[4 * r] = R[3 * r]; T[4 * r + 1] = R[3 * r + 1]; T[4 * r + 2] = R[3 * r + 2]; T[4 * r + 3] = p[r];
    }
    T[12] = T[13] = T[14] = 0.0; T[15] = 1.0;
}

/* tr(A B^T) */
static double trace_abt(const double *A, const double *B)
{
    double s = 0.0;
    for (int k = 0; k < 16; ++k) s += A[k] * B[k];
    return s;
}

/* A_j and its first and second derivative in q_j: Pre * Motion^(d)(q) * Post. */
static void joint_matrices(const manip_joint *J, double q, double *A, double *dA, double *ddA)
{
    double Rpre[9], ppre[3], Rpost[9], ppost[3], Pre[16], Post[16], Mo[16], dMo[16], ddMo[16], t[16];
    manip_joint_pre_post(J, Rpre, ppre, Rpost, ppost);
    mat4_from(Pre, Rpre, ppre);
    mat4_from(Post, Rpost, ppost);
    mat4_identity(Mo);
    memset(dMo, 0, sizeof dMo);
    memset(ddMo, 0, sizeof ddMo);
    if (J->type == MANIP_REVOLUTE) {
        const double c = cos(q), s = sin(q);
        Mo[0] = c; Mo[1] = -s; Mo[4] = s; Mo[5] = c;
        dMo[0] = -s; dMo[1] = -c; dMo[4] = c; dMo[5] = -s;
        ddMo[0] = -c; ddMo[1] = s; ddMo[4] = -s; ddMo[5] = -c;
    } else {
        Mo[11] = q;
        dMo[11] = 1.0;
    }
    mat4_mul(t, Pre, Mo);
    mat4_mul(A, t, Post);
    mat4_mul(t, Pre, dMo);
    mat4_mul(dA, t, Post);
    mat4_mul(t, Pre, ddMo);
    mat4_mul(ddA, t, Post);
}

/* eq. 2.21: J = [[int r r^T, m c], [m c^T, m]] from the inertia about the COM. */
static void pseudo_inertia(const manip_link *L, double *J)
{
    double I[9];
    manip_inertia_matrix(L->inertia, I);
    const double *c = L->com, m = L->mass, cc = v3_dot(c, c);
    for (int r = 0; r < 3; ++r)
        for (int k = 0; k < 3; ++k) I[3 * r + k] += m * ((r == k ? cc : 0.0) - c[r] * c[k]); /* about the origin */
    const double half_tr = 0.5 * (I[0] + I[4] + I[8]);
    for (int r = 0; r < 3; ++r) {
        for (int k = 0; k < 3; ++k) J[4 * r + k] = (r == k ? half_tr : 0.0) - I[3 * r + k];
        J[4 * r + 3] = J[12 + r] = m * c[r];
    }
    J[15] = m;
}

int manip_lagrange(manip_model *m, const double *q, double *D, double *Dijk, double *g)
{
    int rc = manip_check_ready(m, q, m->n, "q");
    if (rc) return rc;
    const int n = m->n;
    const size_t nn = (size_t)n * (size_t)n;
    double *A = malloc(sizeof(double) * 16 * (size_t)n * 3);
    double *T = malloc(sizeof(double) * 16 * (size_t)(n + 1));  /* T[0] = I, T[p+1] = T_p */
    double *rel = malloc(sizeof(double) * 16 * nn);             /* rel[j][p] = A_{j+1} ... A_p (j <= p) */
    double *U = malloc(sizeof(double) * 16 * nn);               /* U[p][j] = dT_p/dq_j */
    double *Y = malloc(sizeof(double) * 16 * nn);               /* Y[p][i] = U[p][i] J_p (for the traces) */
    if (!A || !T || !rel || !U || !Y) {
        free(A); free(T); free(rel); free(U); free(Y);
        return manip_fail(m, MANIP_ENOMEM, "out of memory in manip_lagrange (n = %d)", n);
    }
    double *dA = A + 16 * n, *ddA = A + 32 * n;
    for (int j = 0; j < n; ++j) joint_matrices(&m->joint[j], q[j], A + 16 * j, dA + 16 * j, ddA + 16 * j);
    mat4_identity(T);
    for (int p = 0; p < n; ++p) mat4_mul(T + 16 * (p + 1), T + 16 * p, A + 16 * p);
    for (int j = 0; j < n; ++j) {
        double *r = rel + 16 * ((size_t)j * n + j);
        mat4_identity(r);
        for (int p = j + 1; p < n; ++p) mat4_mul(rel + 16 * ((size_t)j * n + p), rel + 16 * ((size_t)j * n + p - 1), A + 16 * p);
    }
    double Jp[16], t[16];
    for (int p = 0; p < n; ++p) {
        pseudo_inertia(&m->eff_link[p], Jp);
        for (int j = 0; j <= p; ++j) {
            double *u = U + 16 * ((size_t)p * n + j);
            mat4_mul(t, T + 16 * j, dA + 16 * j);           /* T_{j-1} dA_j */
            mat4_mul(u, t, rel + 16 * ((size_t)j * n + p)); /* ... A_{j+1}..A_p */
            /* tr(X J U^T) = tr(X (U J)^T) since J is symmetric */
            mat4_mul(Y + 16 * ((size_t)p * n + j), u, Jp);
        }
    }
    if (D) {
        for (int i = 0; i < n; ++i)
            for (int j = 0; j < n; ++j) {
                double s = 0.0;
                for (int p = (i > j ? i : j); p < n; ++p)
                    s += trace_abt(U + 16 * ((size_t)p * n + j), Y + 16 * ((size_t)p * n + i));
                D[i * n + j] = s + (i == j ? m->joint[i].armature : 0.0);
            }
    }
    if (Dijk) {
        double Ujk[16], t2[16];
        memset(Dijk, 0, sizeof(double) * nn * (size_t)n);
        for (int p = 0; p < n; ++p)
            for (int j = 0; j <= p; ++j)
                for (int k = j; k <= p; ++k) {
                    /* d2T_p/dq_j dq_k, j <= k */
                    if (j == k) {
                        mat4_mul(t, T + 16 * j, ddA + 16 * j);
                        mat4_mul(Ujk, t, rel + 16 * ((size_t)j * n + p));
                    } else {
                        mat4_mul(t, T + 16 * j, dA + 16 * j);
                        mat4_mul(t2, t, rel + 16 * ((size_t)j * n + k - 1));
                        mat4_mul(t, t2, dA + 16 * k);
                        mat4_mul(Ujk, t, rel + 16 * ((size_t)k * n + p));
                    }
                    for (int i = 0; i <= p; ++i) {
                        const double tr = trace_abt(Ujk, Y + 16 * ((size_t)p * n + i));
                        Dijk[((size_t)i * n + j) * n + k] += tr;
                        if (k != j) Dijk[((size_t)i * n + k) * n + j] += tr;
                    }
                }
    }
    if (g) {
        for (int i = 0; i < n; ++i) {
            double s = 0.0;
            for (int p = i; p < n; ++p) {
                const manip_link *L = &m->eff_link[p];
                const double *u = U + 16 * ((size_t)p * n + i);
                for (int r = 0; r < 3; ++r) {
                    const double ur = u[4 * r] * L->com[0] + u[4 * r + 1] * L->com[1] + u[4 * r + 2] * L->com[2] + u[4 * r + 3];
                    s -= L->mass * m->gravity[r] * ur;
                }
            }
            g[i] = s;
        }
    }
    free(A); free(T); free(rel); free(U); free(Y);
    return MANIP_OK;
}
