/*
 * sundials_kernels.h: optimized operations installed on SUNDIALS' own serial
 * N_Vector, dense SUNMatrix and dense linear solver (see sundials_kernels.c).
 */
#ifndef MANIP_FMU_SUNDIALS_KERNELS_H
#define MANIP_FMU_SUNDIALS_KERNELS_H

#include <sundials/sundials_linearsolver.h>
#include <sundials/sundials_matrix.h>
#include <sundials/sundials_nvector.h>

/* Install on a serial N_Vector before CVODE clones it (clones copy the ops). */
void fmu_fast_nvector(N_Vector v);
/* Install on a SUNDenseMatrix before it is given to CVODE. */
void fmu_fast_dense_matrix(SUNMatrix A);
/* Install on a SUNLinSol_Dense solver: LU with partial pivoting, as SUNDIALS', of the half-size Schur
 * complement where the matrix is the Newton matrix of a second-order system. */
void fmu_fast_dense_solver(SUNLinearSolver LS);

#endif
