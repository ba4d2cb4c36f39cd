/*
 * model_exchange.c: the arm for an importer that integrates it (FMI 2.0 and 3.0 Model Exchange), over the
 * same model, modes and events as the Co-Simulation (dynamics.c, events.c):
 *
 *   states      x = (q, qd), 2 n
 *   derivatives der(q) = qd and der(qd) = qdd in the current mode; a locked joint (stuck by friction, or on
 *               a stop) has der(q_i) = der(qd_i) = 0 exactly, so that it stays exactly at rest under any
 *               importer's solver
 *   indicators  2 n: joint i's stick-slip indicator (1 where friction has no modes), then its stop indicator
 *               (1 where it has no stop): each positive in its mode, as the Co-Simulation's roots
 *   events      at Event Mode each indicator at or below 0 is the event the Co-Simulation's root finder
 *               reports (a sliding joint stopped, a stuck one slips, a stop is hit or left), handled alike;
 *               with none, inputs that changed are checked as at a communication point. One pass settles
 *               the modes: no further iteration is needed.
 */
#include "instance.h"

#include <math.h>
#include <string.h>

static int count_ok(fmu_instance *fi, const char *fn, size_t got, size_t want, const void *array)
{
    if (got != want) {
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "%s: %llu values given, the FMU has %llu", fn,
                (unsigned long long)got, (unsigned long long)want);
        return 0;
    }
    return fmu_arrays_given(fi, fn, want, array, array);
}

static void state_vector(const fmu_instance *fi, double *x)
{
    memcpy(x, fi->q, (size_t)fi->n * sizeof(double));
    memcpy(x + fi->n, fi->qd, (size_t)fi->n * sizeof(double));
}

fmu_status fmu_me_set_time(fmu_instance *fi, double t)
{
    if (!isfinite(t)) {
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "SetTime: time %g is not finite", t);
        return FMU_ERROR;
    }
    fi->time = t;
    fi->outputs_valid = 0;
    return FMU_OK;
}

fmu_status fmu_me_set_states(fmu_instance *fi, const double *x, size_t nx)
{
    if (!count_ok(fi, "SetContinuousStates", nx, FMU_ME_STATES(fi), x)) return FMU_ERROR;
    for (size_t k = 0; k < nx; ++k)
        if (!isfinite(x[k])) {
            fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "SetContinuousStates: state %llu (%s[%d]) = %g is not finite",
                    (unsigned long long)k + 1, k < (size_t)fi->n ? "q" : "qd", (int)(k % (size_t)fi->n) + 1, x[k]);
            return FMU_ERROR;
        }
    memcpy(fi->q, x, (size_t)fi->n * sizeof(double));
    memcpy(fi->qd, x + fi->n, (size_t)fi->n * sizeof(double));
    fi->outputs_valid = 0;
    return FMU_OK;
}

fmu_status fmu_me_get_states(fmu_instance *fi, double *x, size_t nx)
{
    if (!count_ok(fi, "GetContinuousStates", nx, FMU_ME_STATES(fi), x)) return FMU_ERROR;
    if (fmu_update_outputs(fi, 1u << G_STATE)) return FMU_ERROR; /* q0, qd0 before initialization ends */
    state_vector(fi, x);
    return FMU_OK;
}

fmu_status fmu_me_get_nominals(fmu_instance *fi, double *x, size_t nx)
{
    if (!count_ok(fi, "GetNominalsOfContinuousStates", nx, FMU_ME_STATES(fi), x)) return FMU_ERROR;
    for (size_t k = 0; k < nx; ++k) x[k] = 1.0;
    return FMU_OK;
}

fmu_status fmu_me_get_derivatives(fmu_instance *fi, double *dx, size_t nx)
{
    if (!count_ok(fi, "GetDerivatives", nx, FMU_ME_STATES(fi), dx)) return FMU_ERROR;
    if (fmu_update_outputs(fi, 1u << G_DYNAMICS)) return FMU_ERROR; /* qdd, in the current mode */
    const int n = fi->n;
    for (int i = 0; i < n; ++i) {
        const int locked = fi->stuck[i] || fi->at_limit[i];
        dx[i] = locked ? 0.0 : fi->qd[i];
        dx[n + i] = locked ? 0.0 : fi->qdd[i];
    }
    return FMU_OK;
}

int fmu_me_update_indicators(fmu_instance *fi)
{
    double x[2 * MANIP_MAX_DOF];
    state_vector(fi, x);
    return fmu_event_indicators(fi, fi->time, x, NULL, fi->z, fi->z + fi->n);
}

fmu_status fmu_me_get_event_indicators(fmu_instance *fi, double *z, size_t nz)
{
    if (!count_ok(fi, "GetEventIndicators", nz, FMU_ME_INDICATORS(fi), z)) return FMU_ERROR;
    if (fmu_update_outputs(fi, 1u << G_EVENTS)) return FMU_ERROR;
    memcpy(z, fi->z, nz * sizeof(double));
    return FMU_OK;
}

fmu_status fmu_me_enter_event_mode(fmu_instance *fi)
{
    fi->state = ST_EVENT;
    return FMU_OK;
}

fmu_status fmu_me_update_discrete_states(fmu_instance *fi, int *states_changed)
{
    const int n = fi->n;
    double x0[2 * MANIP_MAX_DOF], x1[2 * MANIP_MAX_DOF];
    state_vector(fi, x0);
    if (fmu_update_outputs(fi, 1u << G_EVENTS)) return FMU_ERROR;
    int friction[MANIP_MAX_DOF], stop[MANIP_MAX_DOF], any = 0;
    for (int i = 0; i < n; ++i) {
        friction[i] = fi->z[i] <= 0.0;
        stop[i] = fi->z[n + i] <= 0.0;
        any |= friction[i] || stop[i];
    }
    int failed = any ? fmu_handle_events(fi, fi->time, friction, stop) : fmu_check_modes(fi, NULL);
    if (failed) {
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "event handling failed at t = %.9g: %s", fi->time,
                manip_error(fi->model));
        return FMU_ERROR;
    }
    fi->outputs_valid = 0;
    state_vector(fi, x1);
    *states_changed = memcmp(x0, x1, 2 * (size_t)n * sizeof(double)) != 0;
    return FMU_OK;
}

fmu_status fmu_me_enter_continuous_mode(fmu_instance *fi)
{
    fi->state = ST_CONTINUOUS;
    return FMU_OK;
}

fmu_status fmu_me_completed_step(fmu_instance *fi, int *enter_event_mode)
{
    fmu_update_starting(fi); /* a joint released from rest that is under way drops its indicators' offsets */
    fi->outputs_valid &= ~(1u << G_EVENTS);
    *enter_event_mode = 0;
    return FMU_OK;
}
