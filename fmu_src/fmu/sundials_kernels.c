/*
 * sundials_kernels.c: optimized kernels for the SUNDIALS objects CVODE uses in
 * its inner loop: the serial N_Vector, the dense SUNMatrix and the dense LU
 * linear solver.
 *
 * Why: Debian's libsundials-dev (6.4.1, bookworm) is compiled without
 * optimization. objdump of Vaxpy_Serial shows -O0 code (every operand through
 * the stack), and for the 14 states of a 7-joint arm CVODE's vector and dense
 * LU calls cost about as much as the dynamics. We keep SUNDIALS' own objects
 * and replace only their operation pointers (the ops tables are per object and
 * are copied to clones). Each replacement computes exactly what the SUNDIALS
 * routine computes, on the public content layout (NV_DATA_S, SM_COLS_D, the
 * dense solver's pivots), except the dense solver's setup and solve: where the
 * matrix is the Newton matrix of a second-order system (x = (q, qd)), they
 * solve its half-size Schur complement (same solution, to rounding).
 *
 * Aliasing: SUNDIALS allows the output vector to be one of the inputs. Every
 * loop below reads element i of all inputs before it writes element i.
 */
#include "sundials_kernels.h"

#include <math.h>
#include <nvector/nvector_serial.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#if SUNDIALS_VERSION_MAJOR >= 7 /* SUNLS_SUCCESS and SUNLS_ILL_INPUT became SUNErrCodes */
#include <sundials/sundials_errors.h>
#define LS_SUCCESS SUN_SUCCESS
#define LS_BAD_INPUT SUN_ERR_ARG_INCOMPATIBLE
#else
#define LS_SUCCESS SUNLS_SUCCESS
#define LS_BAD_INPUT SUNLS_ILL_INPUT
#endif

#define LEN(v) ((long)NV_LENGTH_S(v))
#define DATA(v) NV_DATA_S(v)

/* ---- N_Vector (serial) -------------------------------------------------- */

static void linear_sum(sunrealtype a, N_Vector x, sunrealtype b, N_Vector y, N_Vector z)
{
    const sunrealtype *xd = DATA(x), *yd = DATA(y);
    sunrealtype *zd = DATA(z);
    for (long i = 0, n = LEN(x); i < n; ++i) zd[i] = a * xd[i] + b * yd[i];
}

static void vconst(sunrealtype c, N_Vector z)
{
    sunrealtype *zd = DATA(z);
    for (long i = 0, n = LEN(z); i < n; ++i) zd[i] = c;
}

static void prod(N_Vector x, N_Vector y, N_Vector z)
{
    const sunrealtype *xd = DATA(x), *yd = DATA(y);
    sunrealtype *zd = DATA(z);
    for (long i = 0, n = LEN(x); i < n; ++i) zd[i] = xd[i] * yd[i];
}

static void vdiv(N_Vector x, N_Vector y, N_Vector z)
{
    const sunrealtype *xd = DATA(x), *yd = DATA(y);
    sunrealtype *zd = DATA(z);
    for (long i = 0, n = LEN(x); i < n; ++i) zd[i] = xd[i] / yd[i];
}

static void scale(sunrealtype c, N_Vector x, N_Vector z)
{
    const sunrealtype *xd = DATA(x);
    sunrealtype *zd = DATA(z);
    for (long i = 0, n = LEN(x); i < n; ++i) zd[i] = c * xd[i];
}

static void vabs(N_Vector x, N_Vector z)
{
    const sunrealtype *xd = DATA(x);
    sunrealtype *zd = DATA(z);
    for (long i = 0, n = LEN(x); i < n; ++i) zd[i] = fabs(xd[i]);
}

static void inv(N_Vector x, N_Vector z)
{
    const sunrealtype *xd = DATA(x);
    sunrealtype *zd = DATA(z);
    for (long i = 0, n = LEN(x); i < n; ++i) zd[i] = 1.0 / xd[i];
}

static void add_const(N_Vector x, sunrealtype b, N_Vector z)
{
    const sunrealtype *xd = DATA(x);
    sunrealtype *zd = DATA(z);
    for (long i = 0, n = LEN(x); i < n; ++i) zd[i] = xd[i] + b;
}

static sunrealtype dot(N_Vector x, N_Vector y)
{
    const sunrealtype *xd = DATA(x), *yd = DATA(y);
    sunrealtype s = 0.0;
    for (long i = 0, n = LEN(x); i < n; ++i) s += xd[i] * yd[i];
    return s;
}

static sunrealtype max_norm(N_Vector x)
{
    const sunrealtype *xd = DATA(x);
    sunrealtype m = 0.0;
    for (long i = 0, n = LEN(x); i < n; ++i)
        if (fabs(xd[i]) > m) m = fabs(xd[i]);
    return m;
}

static sunrealtype wsqr_sum(N_Vector x, N_Vector w)
{
    const sunrealtype *xd = DATA(x), *wd = DATA(w);
    sunrealtype s = 0.0;
    for (long i = 0, n = LEN(x); i < n; ++i) {
        const sunrealtype p = xd[i] * wd[i];
        s += p * p;
    }
    return s;
}

/* ||x||_WRMS = sqrt(sum (x_i w_i)^2 / N) */
static sunrealtype wrms_norm(N_Vector x, N_Vector w)
{
    return sqrt(wsqr_sum(x, w) / (sunrealtype)LEN(x));
}

static sunrealtype vmin(N_Vector x)
{
    const sunrealtype *xd = DATA(x);
    sunrealtype m = xd[0];
    for (long i = 1, n = LEN(x); i < n; ++i)
        if (xd[i] < m) m = xd[i];
    return m;
}

/* z = sum_k c_k X_k (CVODE's predictor and interpolation) */
static int linear_combination(int nvec, sunrealtype *c, N_Vector *X, N_Vector z)
{
    sunrealtype *zd = DATA(z);
    const long n = LEN(z);
    for (long i = 0; i < n; ++i) {
        sunrealtype s = 0.0;
        for (int k = 0; k < nvec; ++k) s += c[k] * DATA(X[k])[i];
        zd[i] = s;
    }
    return 0;
}

/* Z_k = c_k x + Y_k */
static int scale_add_multi(int nvec, sunrealtype *c, N_Vector x, N_Vector *Y, N_Vector *Z)
{
    const sunrealtype *xd = DATA(x);
    const long n = LEN(x);
    for (long i = 0; i < n; ++i) {
        const sunrealtype xi = xd[i];
        for (int k = 0; k < nvec; ++k) DATA(Z[k])[i] = c[k] * xi + DATA(Y[k])[i];
    }
    return 0;
}

void fmu_fast_nvector(N_Vector v)
{
    struct _generic_N_Vector_Ops *o = v->ops;
    o->nvlinearsum = linear_sum;
    o->nvconst = vconst;
    o->nvprod = prod;
    o->nvdiv = vdiv;
    o->nvscale = scale;
    o->nvabs = vabs;
    o->nvinv = inv;
    o->nvaddconst = add_const;
    o->nvdotprod = dot;
    o->nvmaxnorm = max_norm;
    o->nvwrmsnorm = wrms_norm;
    o->nvmin = vmin;
    o->nvwsqrsumlocal = wsqr_sum;
    o->nvdotprodlocal = dot;
    o->nvmaxnormlocal = max_norm;
    o->nvminlocal = vmin;
    o->nvlinearcombination = linear_combination;
    o->nvscaleaddmulti = scale_add_multi;
}

/* ---- SUNMatrix (dense, column-major) --------------------------------------- */

static int mat_zero(SUNMatrix A)
{
    sunrealtype *a = SM_DATA_D(A);
    for (long k = 0, n = (long)SM_LDATA_D(A); k < n; ++k) a[k] = 0.0;
    return 0;
}

static int mat_copy(SUNMatrix A, SUNMatrix B)
{
    if (SM_ROWS_D(A) != SM_ROWS_D(B) || SM_COLUMNS_D(A) != SM_COLUMNS_D(B)) return -1;
    const sunrealtype *a = SM_DATA_D(A);
    sunrealtype *b = SM_DATA_D(B);
    for (long k = 0, n = (long)SM_LDATA_D(A); k < n; ++k) b[k] = a[k];
    return 0;
}

/* A = c A + I  (CVODE's Newton matrix I - gamma J) */
static int mat_scale_add_i(sunrealtype c, SUNMatrix A)
{
    sunrealtype *a = SM_DATA_D(A);
    const long m = (long)SM_ROWS_D(A), n = (long)SM_COLUMNS_D(A);
    for (long k = 0; k < m * n; ++k) a[k] *= c;
    for (long j = 0; j < n && j < m; ++j) a[j * m + j] += 1.0;
    return 0;
}

/* CVODE keeps a saved Jacobian made by SUNMatClone: it gets the fast ops too. */
static SUNMatrix mat_clone(SUNMatrix A)
{
    SUNMatrix B = SUNDenseMatrix(SM_ROWS_D(A), SM_COLUMNS_D(A), A->sunctx);
    if (B) fmu_fast_dense_matrix(B);
    return B;
}

void fmu_fast_dense_matrix(SUNMatrix A)
{
    A->ops->clone = mat_clone;
    A->ops->zero = mat_zero;
    A->ops->copy = mat_copy;
    A->ops->scaleaddi = mat_scale_add_i;
}

/* ---- dense LU (SUNLinSol_Dense's setup and solve) -------------------------- */

/* LU with partial pivoting in place, column-major with leading dimension lda (as SUNDlsMat_denseGETRF
 * for lda = n): returns 0, or the 1-based column of a zero pivot. */
static long lu_factor(sunrealtype *a, long n, long lda, sunindextype *p)
{
    for (long k = 0; k < n; ++k) {
        sunrealtype *ck = a + k * lda;
        long l = k;
        for (long i = k + 1; i < n; ++i)
            if (fabs(ck[i]) > fabs(ck[l])) l = i;
        p[k] = (sunindextype)l;
        if (ck[l] == 0.0) return k + 1;
        if (l != k)
            for (long j = 0; j < n; ++j) {
                sunrealtype *cj = a + j * lda, t = cj[l];
                cj[l] = cj[k];
                cj[k] = t;
            }
        const sunrealtype r = 1.0 / ck[k];
        for (long i = k + 1; i < n; ++i) ck[i] *= r;
        for (long j = k + 1; j < n; ++j) {
            sunrealtype *cj = a + j * lda;
            const sunrealtype akj = cj[k];
            if (akj != 0.0)
                for (long i = k + 1; i < n; ++i) cj[i] -= akj * ck[i];
        }
    }
    return 0;
}

static void lu_solve(const sunrealtype *a, long n, long lda, const sunindextype *p, sunrealtype *b)
{
    for (long k = 0; k < n; ++k) { /* P b, then L y = b (unit diagonal) */
        const long l = (long)p[k];
        if (l != k) {
            const sunrealtype t = b[l];
            b[l] = b[k];
            b[k] = t;
        }
    }
    for (long k = 0; k < n - 1; ++k) {
        const sunrealtype *ck = a + k * lda, bk = b[k];
        for (long i = k + 1; i < n; ++i) b[i] -= ck[i] * bk;
    }
    for (long k = n - 1; k >= 0; --k) { /* U x = y */
        const sunrealtype *ck = a + k * lda;
        b[k] /= ck[k];
        const sunrealtype bk = b[k];
        for (long i = 0; i < k; ++i) b[i] -= ck[i] * bk;
    }
}

/* The Newton matrix of a second-order system. For x = (q, qd) and x' = (qd, a(q, qd)) the Jacobian is
 * J = [[0, I], [A, B]], and CVODE's Newton matrix I - gamma J = [[I, -gamma I], [N21, N22]] with
 * N21 = -gamma A, N22 = I - gamma B. Eliminating x1 = b1 + gamma x2 leaves the m x m system (m = N / 2)
 *   S x2 = b2 - N21 b1,   S = N22 + gamma N21 = I - gamma B - gamma^2 A,
 * an LU of m^3 in place of (2 m)^3. setup takes this route where the top blocks are exactly I and -gamma I
 * (CVODE forms them so from integrator.c's Jacobian: 1 * gamma, 0 * gamma), factoring S in the N22 block
 * (N21 and gamma stay where they are, for solve), and marks it with pivots[0] = -1; any other matrix gets
 * the full LU. */
static int second_order(const sunrealtype *a, long n, sunrealtype *gamma)
{
    if (n == 0 || n % 2) return 0;
    const long m = n / 2;
    const sunrealtype g = -a[m * n]; /* N12[0][0] */
    for (long j = 0; j < n; ++j)
        for (long i = 0; i < m; ++i) {
            const sunrealtype want = j < m ? (i == j ? 1.0 : 0.0) : (i == j - m ? -g : 0.0);
            if (a[j * n + i] != want) return 0;
        }
    *gamma = g;
    return 1;
}

static long reduced_factor(sunrealtype *a, long n, sunrealtype gamma, sunindextype *p)
{
    const long m = n / 2;
    for (long j = 0; j < m; ++j) { /* S = N22 + gamma N21, in N22's place */
        const sunrealtype *n21 = a + j * n + m;
        sunrealtype *s = a + (j + m) * n + m;
        for (long i = 0; i < m; ++i) s[i] += gamma * n21[i];
    }
    p[0] = -1;
    const long bad = lu_factor(a + m * n + m, m, n, p + m);
    return bad ? bad + m : 0;
}

static void reduced_solve(const sunrealtype *a, long n, const sunindextype *p, sunrealtype *b)
{
    const long m = n / 2;
    const sunrealtype gamma = -a[m * n];
    sunrealtype *b1 = b, *b2 = b + m;
    for (long j = 0; j < m; ++j) { /* b2 -= N21 b1 */
        const sunrealtype *n21 = a + j * n + m, bj = b1[j];
        for (long i = 0; i < m; ++i) b2[i] -= n21[i] * bj;
    }
    lu_solve(a + m * n + m, m, n, p + m, b2);
    for (long i = 0; i < m; ++i) b1[i] += gamma * b2[i];
}

static int ls_setup(SUNLinearSolver S, SUNMatrix A)
{
    SUNLinearSolverContent_Dense c = S->content;
    if (SM_ROWS_D(A) != SM_COLUMNS_D(A) || (long)SM_ROWS_D(A) != (long)c->N) {
        c->last_flag = LS_BAD_INPUT;
        return LS_BAD_INPUT;
    }
    sunrealtype *a = SM_DATA_D(A), gamma;
    const long n = (long)c->N;
    c->last_flag = (sunindextype)(second_order(a, n, &gamma) ? reduced_factor(a, n, gamma, c->pivots)
                                                               : lu_factor(a, n, n, c->pivots));
    return c->last_flag > 0 ? SUNLS_LUFACT_FAIL : LS_SUCCESS;
}

static int ls_solve(SUNLinearSolver S, SUNMatrix A, N_Vector x, N_Vector b, sunrealtype tol)
{
    (void)tol;
    SUNLinearSolverContent_Dense c = S->content;
    const long n = (long)c->N;
    sunrealtype *xd = DATA(x);
    const sunrealtype *bd = DATA(b);
    if (xd != bd)
        for (long i = 0; i < n; ++i) xd[i] = bd[i];
    if (n > 0 && c->pivots[0] == -1) reduced_solve(SM_DATA_D(A), n, c->pivots, xd);
    else lu_solve(SM_DATA_D(A), n, n, c->pivots, xd);
    c->last_flag = LS_SUCCESS;
    return LS_SUCCESS;
}

void fmu_fast_dense_solver(SUNLinearSolver LS)
{
    LS->ops->setup = ls_setup;
    LS->ops->solve = ls_solve;
}
