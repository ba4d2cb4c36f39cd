/*
 * outputs.c: outputs computed on demand from the state (q, qd) and inputs.
 */
#include "instance.h"

#include <string.h>

int fmu_update_outputs(fmu_instance *fi, unsigned groups)
{
    if (!fi->controller && (fi->state == ST_INSTANTIATED || fi->state == ST_INITIALIZATION)) {
        /* before the first step q and qd are their start values (an importer that reads them in
         * Initialization Mode, as libcosim does to pass them on, gets q0, not the zeros before it) */
        memcpy(fi->q, fi->q0, (size_t)fi->n * sizeof(double));
        memcpy(fi->qd, fi->qd0, (size_t)fi->n * sizeof(double));
    }
    groups &= ~(1u << G_NONE) & ~(1u << G_STATE) & ~fi->outputs_valid;
    if (!groups) return 0;
    if (fi->state == ST_ERROR) return 0; /* FMI 2: values "for diagnostics", as they were when the error came */
    manip_model *m = fi->model;
    if (fi->controller) { /* its one output group: tau from the inputs */
        if (!m->finalized && manip_finalize(m)) {
            fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "invalid parameter: %s", manip_error(m));
            return -1;
        }
        if (fmu_controller_torque(fi)) {
            fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "computing tau failed: %s", manip_error(m));
            return -1;
        }
        fi->outputs_valid |= groups;
        return 0;
    }
    if (fi->state == ST_INSTANTIATED || fi->state == ST_INITIALIZATION) {
        /* before the first step the outputs follow the start values */
        memcpy(fi->q, fi->q0, (size_t)fi->n * sizeof(double));
        memcpy(fi->qd, fi->qd0, (size_t)fi->n * sizeof(double));
        if (!m->finalized && manip_finalize(m)) {
            fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "invalid parameter: %s", manip_error(m));
            return -1;
        }
    }
    int rc = 0;
    if (groups & (1u << G_DYNAMICS)) rc = fmu_accelerations(fi, fi->time, fi->q, fi->qd, fi->qdd, fi->tau_f,
                                                                     fi->tau_limit);
    if (!rc && (groups & (1u << G_POSE))) rc = manip_tool_pose(m, fi->q, fi->p_tool, fi->quat_tool);
    if (!rc && (groups & (1u << G_ENERGY))) rc = manip_energy(m, fi->q, fi->qd, &fi->kinetic_energy,
                                                                  &fi->potential_energy);
    if (!rc && (groups & (1u << G_EVENTS))) rc = fmu_me_update_indicators(fi);
    if (rc) {
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "computing outputs failed: %s", manip_error(m));
        return -1;
    }
    fi->outputs_valid |= groups;
    return 0;
}
