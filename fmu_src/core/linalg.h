/*
 * linalg.h: small dense factorizations for the core (row-major, n x n).
 */
#ifndef MANIP_LINALG_H
#define MANIP_LINALG_H

/* In-place Cholesky A = L L^T (lower triangle of A overwritten by L).
 * Returns 0, or k+1 if the leading minor of order k+1 is not positive. */
int chol_factor(double *A, int n, int lda);
/* Solve L L^T x = b in place (b overwritten by x). */
void chol_solve(const double *L, int n, int lda, double *b);
/* Solve L L^T X = B in place for the n x cols row-major B (leading dimension ldx): whole rows at a time, so
 * that the inner loops run along the columns. */
void chol_solve_rows(const double *L, int n, int lda, double *X, int cols, int ldx);
/* LU with partial pivoting, in place. Returns 0 or k+1 for a zero pivot. */
int lu_factor(double *A, int n, int *piv);
/* Solve A x = b with the LU factors (b overwritten). */
void lu_solve(const double *LU, int n, const int *piv, double *b);
/* Solve A^T x = b with the LU factors of A (b overwritten). */
void lu_solve_t(const double *LU, int n, const int *piv, double *b);

#endif
