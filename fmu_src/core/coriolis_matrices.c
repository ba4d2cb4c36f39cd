/*
 * coriolis_matrices.c: the configuration-space form of the lecture,
 *   V(q, qd) = B(q) [qd qd] + C(q) [qd^2],
 * with [qd qd] = (qd1 qd2, qd1 qd3, ..., qd_{n-1} qd_n) and [qd^2] = (qd1^2, ..., qdn^2).
 * V is quadratic in qd, so with unit vectors e_j:
 *   C[:, j] = V(q, e_j),   B[:, (j,k)] = V(q, e_j + e_k) - V(q, e_j) - V(q, e_k).
 */
#include "model_internal.h"

#include <stdlib.h>

int manip_config_space(manip_model *m, const double *q, double *B, double *C)
{
    int rc = manip_check_ready(m, q, m->n, "q");
    if (rc) return rc;
    const int n = m->n, npair = n * (n - 1) / 2;
    double *e = calloc((size_t)n, sizeof *e), *v = calloc((size_t)n, sizeof *v);
    double *Cc = calloc((size_t)n * (size_t)n, sizeof *Cc); /* column j of C, stored contiguously */
    if (!e || !v || !Cc) {
        free(e); free(v); free(Cc);
        return manip_fail(m, MANIP_ENOMEM, "out of memory in manip_config_space");
    }
    for (int j = 0; j < n && !rc; ++j) {
        e[j] = 1.0;
        rc = manip_coriolis(m, q, e, Cc + (size_t)j * n);
        e[j] = 0.0;
        if (C && !rc)
            for (int i = 0; i < n; ++i) C[i * n + j] = Cc[(size_t)j * n + i];
    }
    int col = 0;
    for (int j = 0; j < n && !rc; ++j)
        for (int k = j + 1; k < n && !rc; ++k, ++col) {
            e[j] = e[k] = 1.0;
            rc = manip_coriolis(m, q, e, v);
            e[j] = e[k] = 0.0;
            if (B && !rc)
                for (int i = 0; i < n; ++i)
                    B[i * npair + col] = v[i] - Cc[(size_t)j * n + i] - Cc[(size_t)k * n + i];
        }
    free(e); free(v); free(Cc);
    return rc;
}
