/*
 * test_sundials_kernels.c: every operation sundials_kernels.c installs gives
 * what SUNDIALS' own serial N_Vector, dense SUNMatrix and dense LU solver give
 * on the same random data, including outputs aliased with inputs.
 */
#include <math.h>
#include <nvector/nvector_serial.h>
#include <stdio.h>
#include <stdlib.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include "sundials_kernels.h"

#if SUNDIALS_VERSION_MAJOR >= 7
#define COMM_NULL SUN_COMM_NULL
#else
#define COMM_NULL NULL
#endif

enum { N = 14 };
static int failures = 0, checks = 0;

static void close_to(const char *what, double got, double want, double rtol)
{
    ++checks;
    if (!(fabs(got - want) <= rtol * fmax(1.0, fabs(want)))) {
        ++failures;
        printf("FAIL %s: got %.17g, want %.17g\n", what, got, want);
    }
}

static void same_vec(const char *what, N_Vector got, N_Vector want, double rtol)
{
    for (int i = 0; i < N; ++i) close_to(what, NV_Ith_S(got, i), NV_Ith_S(want, i), rtol);
}

static double urand(void) { return 2.0 * (double)rand() / (double)RAND_MAX - 1.0; }

static void fill(N_Vector a, N_Vector b, double lo)
{
    for (int i = 0; i < N; ++i) NV_Ith_S(a, i) = NV_Ith_S(b, i) = lo + urand();
}

int main(void)
{
    SUNContext ctx;
    if (SUNContext_Create(COMM_NULL, &ctx)) return 2;
    srand(7);
    N_Vector ref[4], fast[4];
    for (int k = 0; k < 4; ++k) {
        ref[k] = N_VNew_Serial(N, ctx);
        fast[k] = N_VNew_Serial(N, ctx);
        if (!ref[k] || !fast[k]) return 2;
    }
    fmu_fast_nvector(fast[0]);
    for (int k = 1; k < 4; ++k) { /* clones carry the fast ops, as CVODE's vectors do */
        N_VDestroy(fast[k]);
        fast[k] = N_VClone(fast[0]);
    }
    for (int trial = 0; trial < 20; ++trial) {
        for (int k = 0; k < 4; ++k) fill(ref[k], fast[k], k == 2 ? 2.0 : 0.0); /* vector 2 has no zeros */
        const double a = urand(), b = urand();
        N_VLinearSum(a, ref[0], b, ref[1], ref[3]);
        N_VLinearSum(a, fast[0], b, fast[1], fast[3]);
        same_vec("linear sum", fast[3], ref[3], 1e-15);
        N_VLinearSum(a, ref[0], b, ref[1], ref[1]); /* z aliases y */
        N_VLinearSum(a, fast[0], b, fast[1], fast[1]);
        same_vec("linear sum aliased", fast[1], ref[1], 1e-15);
        N_VProd(ref[0], ref[2], ref[3]);
        N_VProd(fast[0], fast[2], fast[3]);
        same_vec("prod", fast[3], ref[3], 0.0);
        N_VDiv(ref[0], ref[2], ref[3]);
        N_VDiv(fast[0], fast[2], fast[3]);
        same_vec("div", fast[3], ref[3], 0.0);
        N_VScale(a, ref[0], ref[3]);
        N_VScale(a, fast[0], fast[3]);
        same_vec("scale", fast[3], ref[3], 0.0);
        N_VAbs(ref[0], ref[3]);
        N_VAbs(fast[0], fast[3]);
        same_vec("abs", fast[3], ref[3], 0.0);
        N_VInv(ref[2], ref[3]);
        N_VInv(fast[2], fast[3]);
        same_vec("inv", fast[3], ref[3], 0.0);
        N_VAddConst(ref[0], b, ref[3]);
        N_VAddConst(fast[0], b, fast[3]);
        same_vec("add const", fast[3], ref[3], 0.0);
        N_VConst(a, ref[3]);
        N_VConst(a, fast[3]);
        same_vec("const", fast[3], ref[3], 0.0);
        close_to("dot", N_VDotProd(fast[0], fast[2]), N_VDotProd(ref[0], ref[2]), 1e-14);
        close_to("max norm", N_VMaxNorm(fast[0]), N_VMaxNorm(ref[0]), 0.0);
        close_to("wrms norm", N_VWrmsNorm(fast[0], fast[2]), N_VWrmsNorm(ref[0], ref[2]), 1e-15);
        close_to("min", N_VMin(fast[0]), N_VMin(ref[0]), 0.0);
        double c[3] = {a, b, 0.5};
        N_VLinearCombination(3, c, ref, ref[0]); /* z aliases X[0], as in CVODE's predictor */
        N_VLinearCombination(3, c, fast, fast[0]);
        same_vec("linear combination", fast[0], ref[0], 1e-14);
        N_Vector Yr[2] = {ref[1], ref[2]}, Yf[2] = {fast[1], fast[2]};
        N_VScaleAddMulti(2, c, ref[0], Yr, Yr); /* Z aliases Y */
        N_VScaleAddMulti(2, c, fast[0], Yf, Yf);
        same_vec("scale add multi 1", fast[1], ref[1], 1e-15);
        same_vec("scale add multi 2", fast[2], ref[2], 1e-15);
    }

    /* dense matrix ops and the LU solve of the Newton matrix I - gamma J */
    SUNMatrix Ar = SUNDenseMatrix(N, N, ctx), Af = SUNDenseMatrix(N, N, ctx);
    if (!Ar || !Af) return 2;
    fmu_fast_dense_matrix(Af);
    SUNMatrix Bf = SUNMatClone(Af), Br = SUNMatClone(Ar);
    SUNLinearSolver Lr = SUNLinSol_Dense(ref[0], Ar, ctx), Lf = SUNLinSol_Dense(fast[0], Af, ctx);
    if (!Bf || !Br || !Lr || !Lf) return 2;
    fmu_fast_dense_solver(Lf);
    if (SUNLinSolInitialize(Lr) || SUNLinSolInitialize(Lf)) return 2;
    for (int trial = 0; trial < 20; ++trial) {
        for (int j = 0; j < N; ++j)
            for (int i = 0; i < N; ++i) SM_ELEMENT_D(Br, i, j) = SM_ELEMENT_D(Bf, i, j) = 3.0 * urand();
        if (SUNMatCopy(Br, Ar) || SUNMatCopy(Bf, Af)) return 2; /* the saved Jacobian's clone copies fast */
        const double gamma = 0.01 + 0.2 * (1.0 + urand());
        if (SUNMatScaleAddI(-gamma, Ar) || SUNMatScaleAddI(-gamma, Af)) return 2;
        for (int j = 0; j < N; ++j)
            for (int i = 0; i < N; ++i) close_to("scale add I", SM_ELEMENT_D(Af, i, j), SM_ELEMENT_D(Ar, i, j), 0.0);
        if (SUNLinSolSetup(Lr, Ar) || SUNLinSolSetup(Lf, Af)) return 3;
        fill(ref[1], fast[1], 0.0);
        if (SUNLinSolSolve(Lr, Ar, ref[2], ref[1], 0.0) || SUNLinSolSolve(Lf, Af, fast[2], fast[1], 0.0)) return 3;
        same_vec("LU solve", fast[2], ref[2], 1e-12);
    }
    /* the Newton matrix of a second-order system, J = [[0, I], [A, B]] as integrator.c's Jacobian: the fast
     * solver's half-size Schur complement gives SUNDIALS' full LU solution */
    for (int trial = 0; trial < 20; ++trial) {
        const int m = N / 2;
        for (int j = 0; j < N; ++j)
            for (int i = 0; i < N; ++i)
                SM_ELEMENT_D(Br, i, j) = SM_ELEMENT_D(Bf, i, j) = i < m ? (j == m + i ? 1.0 : 0.0) : 30.0 * urand();
        if (SUNMatCopy(Br, Ar) || SUNMatCopy(Bf, Af)) return 2;
        const double gamma = 0.001 + 0.2 * (1.0 + urand());
        if (SUNMatScaleAddI(-gamma, Ar) || SUNMatScaleAddI(-gamma, Af)) return 2;
        if (SUNLinSolSetup(Lr, Ar) || SUNLinSolSetup(Lf, Af)) return 3;
        ++checks;
        if (SUNLinSolLastFlag(Lf) != 0 || ((SUNLinearSolverContent_Dense)Lf->content)->pivots[0] != -1) {
            ++failures;
            printf("FAIL the second-order Newton matrix was not reduced\n");
        }
        for (int rhs = 0; rhs < 3; ++rhs) {
            fill(ref[1], fast[1], 0.0);
            if (SUNLinSolSolve(Lr, Ar, ref[2], ref[1], 0.0) || SUNLinSolSolve(Lf, Af, fast[2], fast[1], 0.0)) return 3;
            same_vec("second-order solve", fast[2], ref[2], 1e-11);
        }
    }
    SUNMatZero(Af);
    close_to("zero", SM_ELEMENT_D(Af, 3, 5), 0.0, 0.0);
    ++checks;
    if (SUNLinSolSetup(Lf, Af) != SUNLS_LUFACT_FAIL) { /* a singular matrix is reported, as SUNDIALS does */
        ++failures;
        printf("FAIL singular matrix not reported\n");
    }

    SUNLinSolFree(Lr);
    SUNLinSolFree(Lf);
    SUNMatDestroy(Ar);
    SUNMatDestroy(Af);
    SUNMatDestroy(Br);
    SUNMatDestroy(Bf);
    for (int k = 0; k < 4; ++k) {
        N_VDestroy(ref[k]);
        N_VDestroy(fast[k]);
    }
    SUNContext_Free(&ctx);
    printf("%d passed, %d failed\n", checks - failures, failures);
    return failures ? 1 : 0;
}
