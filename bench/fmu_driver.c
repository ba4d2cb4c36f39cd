/*
 * fmu_driver.c: a minimal FMI 2.0 co-simulation master for the benchmark:
 * dlopen the FMU binary, set parameters, drive tau = A sin(w t + phase_i) at
 * a fixed communication step, and report wall time and CVODE statistics.
 *
 *   fmu_driver SO RESOURCE_URI GUID STOP H TOL AMP n VR_TAU[1..n] [VR=VALUE ...]
 *
 * AMP is one amplitude for every joint or n comma-separated ones. The extra argument
 * "derivatives" also passes the torques' time derivatives (fmi2SetRealInputDerivatives,
 * order 1) at every step, so that the FMU extrapolates them over the step.
 */
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String cat,
                   fmi2String msg, ...)
{
    (void)env; (void)cat;
    if (status < fmi2Discard) return;
    va_list ap;
    va_start(ap, msg);
    fprintf(stderr, "[%s] ", name);
    vfprintf(stderr, msg, ap);
    fprintf(stderr, "\n");
    va_end(ap);
}

#define LOAD(T, name) T *name = (T *)dlsym(so, #name); if (!name) { fprintf(stderr, "missing %s\n", #name); return 2; }

int main(int argc, char **argv)
{
    if (argc < 10) { fprintf(stderr, "usage: see the source\n"); return 2; }
    void *so = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!so) { fprintf(stderr, "%s\n", dlerror()); return 2; }
    LOAD(fmi2InstantiateTYPE, fmi2Instantiate)
    LOAD(fmi2SetupExperimentTYPE, fmi2SetupExperiment)
    LOAD(fmi2EnterInitializationModeTYPE, fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationModeTYPE, fmi2ExitInitializationMode)
    LOAD(fmi2SetRealTYPE, fmi2SetReal)
    LOAD(fmi2SetRealInputDerivativesTYPE, fmi2SetRealInputDerivatives)
    LOAD(fmi2SetIntegerTYPE, fmi2SetInteger)
    LOAD(fmi2GetRealTYPE, fmi2GetReal)
    LOAD(fmi2DoStepTYPE, fmi2DoStep)
    LOAD(fmi2FreeInstanceTYPE, fmi2FreeInstance)
    /* manip_fmu_statistics fills these counters, in config.h's FMU_STAT_* order */
    static const char *const stat_names[] = {"steps", "rhs", "roots", "events", "err_fails",
                                             "newton_iters", "lu_setups", "jac_evals", "rhs_jac", "reinits",
                                             "roots_reused", "input_jumps", "limit_events", "modes_kept",
                                             "aba_responses", "conv_fails", "solver_switches"};
    enum { NSTATS = sizeof stat_names / sizeof stat_names[0] };
    void (*stats)(void *, long *) = (void (*)(void *, long *))dlsym(so, "manip_fmu_statistics");
    const double stop = atof(argv[4]), h = atof(argv[5]), tol = atof(argv[6]);
    const int n = atoi(argv[8]);
    if (n < 1 || argc < 9 + n) return 2;
    fmi2ValueReference *vr_tau = malloc(sizeof *vr_tau * (size_t)n);
    double *tau = malloc(sizeof *tau * (size_t)n), *amp = malloc(sizeof *amp * (size_t)n);
    double *dtau = malloc(sizeof *dtau * (size_t)n);
    fmi2Integer *order = malloc(sizeof *order * (size_t)n);
    if (!vr_tau || !tau || !amp || !dtau || !order) return 2;
    for (int i = 0; i < n; ++i) order[i] = 1;
    const char *a = argv[7];
    for (int i = 0; i < n; ++i) { /* "A" or "A1,A2,...,An" */
        char *end;
        amp[i] = strtod(a, &end);
        if (end == a) { fprintf(stderr, "bad amplitude list %s\n", argv[7]); return 2; }
        if (*end == ',') a = end + 1;
        else if (i == 0) { for (int k = 1; k < n; ++k) amp[k] = amp[0]; break; }
        else if (i != n - 1) { fprintf(stderr, "need 1 or %d amplitudes\n", n); return 2; }
    }
    for (int i = 0; i < n; ++i) vr_tau[i] = (fmi2ValueReference)atoi(argv[9 + i]);
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("bench", fmi2CoSimulation, argv[3], argv[2], &cb, fmi2False, fmi2False);
    if (!c) return 3;
    if (fmi2SetupExperiment(c, fmi2True, tol, 0.0, fmi2False, 0.0) || fmi2EnterInitializationMode(c)) return 3;
    int with_derivatives = 0;
    for (int k = 9 + n; k < argc; ++k) { /* VR=VALUE, integers prefixed with i */
        if (strcmp(argv[k], "derivatives") == 0) { with_derivatives = 1; continue; }
        char *eq = strchr(argv[k], '=');
        if (!eq) return 2;
        if (argv[k][0] == 'i') {
            fmi2ValueReference vr = (fmi2ValueReference)atoi(argv[k] + 1);
            fmi2Integer v = atoi(eq + 1);
            if (fmi2SetInteger(c, &vr, 1, &v)) return 3;
        } else {
            fmi2ValueReference vr = (fmi2ValueReference)atoi(argv[k]);
            double v = atof(eq + 1);
            if (fmi2SetReal(c, &vr, 1, &v)) return 3;
        }
    }
    if (fmi2ExitInitializationMode(c)) return 3;
    const long steps = lround(stop / h);
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    double t = 0.0;
    for (long s = 0; s < steps; ++s) {
        for (int i = 0; i < n; ++i) tau[i] = amp[i] * sin(2.0 * t + 0.7 * i);
        if (with_derivatives) /* the master's own cost: only where it sends them */
            for (int i = 0; i < n; ++i) dtau[i] = 2.0 * amp[i] * cos(2.0 * t + 0.7 * i);
        if (fmi2SetReal(c, vr_tau, (size_t)n, tau) ||
            (with_derivatives && fmi2SetRealInputDerivatives(c, vr_tau, (size_t)n, order, dtau) > fmi2Warning) ||
            fmi2DoStep(c, t, h, fmi2True)) {
            fprintf(stderr, "step failed at t = %g\n", t);
            return 4;
        }
        t += h;
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    const double wall = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
    long st[NSTATS] = {0};
    if (stats) stats(c, st);
    printf("wall %.6f", wall);
    for (int k = 0; k < NSTATS; ++k) printf(" %s %ld", stat_names[k], st[k]);
    printf("\n");
    fmi2FreeInstance(c);
    free(vr_tau);
    free(tau);
    free(amp);
    free(dtau);
    free(order);
    return 0;
}
