/*
 * linalg.c: Cholesky and LU for the core's small dense systems.
 */
#include "linalg.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

int chol_factor(double *A, int n, int lda)
{
    for (int j = 0; j < n; ++j) {
        double d = A[j * lda + j];
        for (int k = 0; k < j; ++k) d -= A[j * lda + k] * A[j * lda + k];
        if (!(d > 0.0)) return j + 1;
        const double l = sqrt(d), inv = 1.0 / l;
        A[j * lda + j] = l;
        for (int i = j + 1; i < n; ++i) {
            double s = A[i * lda + j];
            for (int k = 0; k < j; ++k) s -= A[i * lda + k] * A[j * lda + k];
            A[i * lda + j] = s * inv;
        }
    }
    return 0;
}

void chol_solve(const double *L, int n, int lda, double *b)
{
    for (int i = 0; i < n; ++i) {
        double s = b[i];
        for (int k = 0; k < i; ++k) s -= L[i * lda + k] * b[k];
        b[i] = s / L[i * lda + i];
    }
    for (int i = n - 1; i >= 0; --i) {
        double s = b[i];
        for (int k = i + 1; k < n; ++k) s -= L[k * lda + i] * b[k];
        b[i] = s / L[i * lda + i];
    }
}

/* Row i of X over the columns [c0, c0 + W): x_i = (x_i - sum_k l_k x_k) * inv over the rows k0 <= k < k1, with
 * l_k = l[k * lstride]. A block of W columns keeps its partial sums in registers while the rows k stream past;
 * each column's sum runs in the same order whatever the width. Blocks of 8, then 4, then single columns. */
#if defined(__GNUC__)
typedef double v4d __attribute__((vector_size(32))); /* GCC/Clang vectors: AVX in the AVX2 clone, else 2 x SSE2 */

#define V4_LOAD(v, p) memcpy(&(v), (p), sizeof(v4d)) /* unaligned; a macro: no vector crosses a call */

static inline void row_block8(double *xi, const double *X, size_t ldx, const double *l, int lstride, int k0, int k1,
                              double inv, int c0)
{
    v4d a0, a1, x0, x1;
    V4_LOAD(a0, xi + c0);
    V4_LOAD(a1, xi + c0 + 4);
    for (int k = k0; k < k1; ++k) {
        const double lk = l[(size_t)k * (size_t)lstride], *xk = X + (size_t)k * ldx + c0;
        const v4d l4 = {lk, lk, lk, lk};
        V4_LOAD(x0, xk);
        V4_LOAD(x1, xk + 4);
        a0 -= l4 * x0;
        a1 -= l4 * x1;
    }
    const v4d s = {inv, inv, inv, inv};
    a0 *= s;
    a1 *= s;
    memcpy(xi + c0, &a0, sizeof a0);
    memcpy(xi + c0 + 4, &a1, sizeof a1);
}

static inline void row_block4(double *xi, const double *X, size_t ldx, const double *l, int lstride, int k0, int k1,
                              double inv, int c0)
{
    v4d a0, x0;
    V4_LOAD(a0, xi + c0);
    for (int k = k0; k < k1; ++k) {
        const double lk = l[(size_t)k * (size_t)lstride];
        const v4d l4 = {lk, lk, lk, lk};
        V4_LOAD(x0, X + (size_t)k * ldx + c0);
        a0 -= l4 * x0;
    }
    const v4d s = {inv, inv, inv, inv};
    a0 *= s;
    memcpy(xi + c0, &a0, sizeof a0);
}
#else
#define CHOL_ROW_BLOCK(W)                                                                                           \
    static inline void row_block##W(double *xi, const double *X, size_t ldx, const double *l, int lstride, int k0, \
                                    int k1, double inv, int c0)                                                     \
    {                                                                                                               \
        double acc[W];                                                                                              \
        for (int c = 0; c < W; ++c) acc[c] = xi[c0 + c];                                                            \
        for (int k = k0; k < k1; ++k) {                                                                             \
            const double lk = l[(size_t)k * (size_t)lstride], *xk = X + (size_t)k * ldx + c0;                       \
            for (int c = 0; c < W; ++c) acc[c] -= lk * xk[c];                                                       \
        }                                                                                                           \
        for (int c = 0; c < W; ++c) xi[c0 + c] = acc[c] * inv;                                                      \
    }
CHOL_ROW_BLOCK(8)
CHOL_ROW_BLOCK(4)
#endif

static inline void row_tail(double *xi, const double *X, size_t ldx, const double *l, int lstride, int k0, int k1,
                            double inv, int c0, int cols)
{
    for (int c = c0; c < cols; ++c) {
        double acc = xi[c];
        for (int k = k0; k < k1; ++k) acc -= l[(size_t)k * (size_t)lstride] * X[(size_t)k * ldx + c];
        xi[c] = acc * inv;
    }
}

static inline void solve_row(double *xi, const double *X, size_t ld, const double *l, int lstride, int k0, int k1,
                             double inv, int cols)
{
    int c0 = 0;
    for (; c0 + 8 <= cols; c0 += 8) row_block8(xi, X, ld, l, lstride, k0, k1, inv, c0);
    for (; c0 + 4 <= cols; c0 += 4) row_block4(xi, X, ld, l, lstride, k0, k1, inv, c0);
    row_tail(xi, X, ld, l, lstride, k0, k1, inv, c0, cols);
}

/* The inner loops run along the columns, each column's sums in the scalar order, so wider vectors change
 * nothing in the result: where the compiler and the C library support it (GCC, x86-64 glibc: ifunc), an AVX2
 * clone is chosen at load time on the CPUs that have it (no FMA: products and sums round as in the scalar code). */
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__) && defined(__GLIBC__)
__attribute__((target_clones("avx2", "default")))
#endif
void chol_solve_rows(const double *L, int n, int lda, double *X, int cols, int ldx)
{
    const size_t ld = (size_t)ldx;
    for (int i = 0; i < n; ++i) /* L Y = B: row i = (row i - sum_{k<i} L_ik row k) / L_ii */
        solve_row(X + (size_t)i * ld, X, ld, L + i * lda, 1, 0, i, 1.0 / L[i * lda + i], cols);
    for (int i = n - 1; i >= 0; --i) /* L^T X = Y: row i = (row i - sum_{k>i} L_ki row k) / L_ii */
        solve_row(X + (size_t)i * ld, X, ld, L + i, lda, i + 1, n, 1.0 / L[i * lda + i], cols);
}

int lu_factor(double *A, int n, int *piv)
{
    for (int k = 0; k < n; ++k) {
        int p = k;
        double best = fabs(A[k * n + k]);
        for (int i = k + 1; i < n; ++i)
            if (fabs(A[i * n + k]) > best) { best = fabs(A[i * n + k]); p = i; }
        piv[k] = p;
        if (best == 0.0) return k + 1;
        if (p != k)
            for (int j = 0; j < n; ++j) { const double t = A[k * n + j]; A[k * n + j] = A[p * n + j]; A[p * n + j] = t; }
        const double inv = 1.0 / A[k * n + k];
        for (int i = k + 1; i < n; ++i) {
            const double l = A[i * n + k] * inv;
            A[i * n + k] = l;
            for (int j = k + 1; j < n; ++j) A[i * n + j] -= l * A[k * n + j];
        }
    }
    return 0;
}

void lu_solve(const double *LU, int n, const int *piv, double *b)
{
    for (int k = 0; k < n; ++k)
        if (piv[k] != k) { const double t = b[k]; b[k] = b[piv[k]]; b[piv[k]] = t; }
    for (int i = 0; i < n; ++i)
        for (int k = 0; k < i; ++k) b[i] -= LU[i * n + k] * b[k];
    for (int i = n - 1; i >= 0; --i) {
        for (int k = i + 1; k < n; ++k) b[i] -= LU[i * n + k] * b[k];
        b[i] /= LU[i * n + i];
    }
}

void lu_solve_t(const double *LU, int n, const int *piv, double *b)
{
    /* A = P^T L U  =>  A^T x = U^T L^T P x = b */
    for (int i = 0; i < n; ++i) {
        for (int k = 0; k < i; ++k) b[i] -= LU[k * n + i] * b[k];
        b[i] /= LU[i * n + i];
    }
    for (int i = n - 1; i >= 0; --i)
        for (int k = i + 1; k < n; ++k) b[i] -= LU[k * n + i] * b[k];
    for (int k = n - 1; k >= 0; --k)
        if (piv[k] != k) { const double t = b[k]; b[k] = b[piv[k]]; b[piv[k]] = t; }
}
