/*
 * call_sequence.c: which FMI call is allowed in which state, from the standard's state tables
 * (FMI 2.0.4 section 4.2.4, the Co-Simulation table; FMI 3.0 section 4.2.1 and the Reference FMUs' masks),
 * restricted to what this FMU provides: Co-Simulation without Event Mode, early return or clocks, and
 * Model Exchange (FMI 2.0.4 section 3.2.3, FMI 3.0 section 3.3) without time events or clocks.
 *
 * A call outside its states gets Error (FMI 3: "when detecting ... a function call not allowed in the
 * current state ..., the FMU must return fmi3Error"). After any Error "the simulation cannot be continued":
 * the instance is in ERROR until fmi*SetFMUState restores a state, or fmi*Reset, or fmi*FreeInstance.
 */
#include "instance.h"

#define I (1u << ST_INSTANTIATED)
#define N (1u << ST_INITIALIZATION)
#define S (1u << ST_STEP)
#define D (1u << ST_STEP_DISCARDED)
#define T (1u << ST_TERMINATED)
#define E (1u << ST_ERROR)
#define V (1u << ST_EVENT)
#define C (1u << ST_CONTINUOUS)

static unsigned allowed_states(const fmu_instance *fi, fmu_call call)
{
    switch (call) {
    case CALL_ANY: return I | N | S | D | T | E | V | C;
    case CALL_SETUP_EXPERIMENT: return I;
    case CALL_ENTER_INIT: return I;
    case CALL_EXIT_INIT: return N;
    case CALL_TERMINATE: return S | D | V | C;
    /* FMI 2 allows getters in its error state, "for diagnostics"; FMI 3 does not. */
    case CALL_GET: return N | S | D | T | V | C | (fi->fmi_version == 2 ? E : 0u);
    case CALL_SET: return I | N | S | V | C; /* which variable, when: can_set (instance.c) */
    /* A state is saved wherever the instance has one; in ERROR there is none worth saving. */
    case CALL_GET_STATE: return I | N | S | D | T | V | C;
    case CALL_DO_STEP: return S;
    case CALL_INPUT_DERIVATIVES: return fi->model_exchange ? 0u : I | N | S;
    case CALL_STATUS: return S | D | T;
    case CALL_DERIVATIVES: return N | S | V | C | T;
    /* Model Exchange (FMI 2.0.4 section 3.2.3, FMI 3.0 section 3.3); none of these in a Co-Simulation */
    case CALL_ME_SET_TIME: return fi->model_exchange ? V | C : 0u;
    case CALL_ME_SET_STATES: return fi->model_exchange ? C : 0u;
    case CALL_ME_GET: return fi->model_exchange ? N | V | C | T | (fi->fmi_version == 2 ? E : 0u) : 0u;
    case CALL_ME_ENTER_EVENT: return fi->model_exchange ? C : 0u;
    case CALL_ME_UPDATE: return fi->model_exchange ? V : 0u;
    case CALL_ME_ENTER_CONTINUOUS: return fi->model_exchange ? V : 0u;
    case CALL_ME_COMPLETED: return fi->model_exchange ? C : 0u;
    case CALL_NOT_PROVIDED: return 0u;
    }
    return 0u;
}

int fmu_allowed(fmu_instance *fi, fmu_call call, const char *fn)
{
    if (allowed_states(fi, call) & (1u << fi->state)) return 1;
    if (call == CALL_NOT_PROVIDED)
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "%s is not provided by this FMU", fn);
    else
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "%s must not be called in state %s", fn, fmu_state_name(fi->state));
    fi->state = ST_ERROR;
    return 0;
}

fmu_status fmu_done(fmu_instance *fi, fmu_status st)
{
    if (st >= FMU_ERROR) fi->state = ST_ERROR;
    return st;
}

int fmu_arrays_given(fmu_instance *fi, const char *fn, size_t nvr, const void *a, const void *b)
{
    if (nvr == 0 || (a && b)) return 1;
    fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "%s: NULL array for %llu values", fn, (unsigned long long)nvr);
    return 0;
}
