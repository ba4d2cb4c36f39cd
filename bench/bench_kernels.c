/*
 * bench_kernels.c: time the core's kernels in C (no Python in the loop).
 * bench/kernels.py loads this as a shared library and passes a model that
 * harness.Dynamics built; states is nstates x 4n (q, qd, qdd, tau).
 */
#include "manip.h"

#include <stdlib.h>
#include <time.h>

enum { K_RNEA = 0, K_CRBA = 1, K_ABA = 2, K_FD_CHOL = 3, K_RNEA_DERIV = 4, K_FD_DERIV = 5 };

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

/* M holds 3 n^2 doubles: the derivative kernels' outputs */
static int run(manip_model *m, int kernel, const double *s, double *out, double *M)
{
    const int n = m->n;
    const double *q = s, *qd = s + n, *qdd = s + 2 * n, *tau = s + 3 * n;
    switch (kernel) {
    case K_RNEA: return manip_rnea(m, q, qd, qdd, 1.0, out);
    case K_CRBA: return manip_mass_matrix(m, q, M);
    case K_ABA: return manip_aba(m, q, qd, tau, out);
    case K_RNEA_DERIV: return manip_rnea_derivatives(m, q, qd, qdd, M, M + n * n);
    case K_FD_DERIV: /* dqdd/dq, dqdd/dqd, dqdd/dtau = M^-1: computeABADerivatives' outputs */
        return manip_fd_derivatives(m, q, qd, tau, NULL, MANIP_FRICTION_NONE, NULL, NULL, NULL, out, M, M + n * n,
                                    M + 2 * n * n, NULL);
    default: return manip_fd_cholesky(m, q, qd, tau, out);
    }
}

/* ns per call (the best of 5 batches of iters/5 calls, against machine noise), or -1 on error. */
double bench_kernel(manip_model *m, int kernel, const double *states, int nstates, int iters)
{
    const int n = m->n, batch = iters / 5 + 1;
    double *out = calloc((size_t)n, sizeof(double)), *M = calloc(3 * (size_t)n * (size_t)n, sizeof(double));
    if (!out || !M) { free(out); free(M); return -1.0; }
    double sink = 0.0, best = -1.0;
    for (int k = 0; k < batch; ++k) /* warm-up, and a check that the kernel accepts every state */
        if (run(m, kernel, states + (size_t)(k % nstates) * 4 * n, out, M)) { free(out); free(M); return -1.0; }
    for (int b = 0; b < 5; ++b) {
        const double t0 = now_ns();
        for (int k = 0; k < batch; ++k) {
            run(m, kernel, states + (size_t)(k % nstates) * 4 * n, out, M);
            sink += out[0] + M[0];
        }
        const double t = (now_ns() - t0) / batch;
        if (best < 0 || t < best) best = t;
    }
    free(out);
    free(M);
    return best + 0.0 * sink;
}
