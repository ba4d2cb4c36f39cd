/*
 * fmi2Functions.c: the FMI 2.0 Co-Simulation and Model Exchange interfaces, a thin layer over instance.c
 * and model_exchange.c.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "instance.h"

typedef struct {
    fmi2CallbackFunctions cb;
    char *name;
} fmi2_env;

static void fmi2_logger(void *env, int status, const char *category, const char *message)
{
    fmi2_env *e = env;
    if (e && e->cb.logger) e->cb.logger(e->cb.componentEnvironment, e->name, (fmi2Status)status, category, "%s", message);
}

/* Every function: the instance, the call logged, and the state table (call_sequence.c) consulted.
 * END: an Error puts the instance in the error state. */
#define BEGIN(fn, call)                                                     \
    fmu_instance *fi = (fmu_instance *)c;                                   \
    if (!fi) return fmi2Error;                                              \
    fmu_log(fi, FMU_OK, LOG_CALLS, "%s", fn);                              \
    if (!fmu_allowed(fi, call, fn)) return fmi2Error
#define END(status) return (fmi2Status)fmu_done(fi, (fmu_status)(status))
#define REQUIRE(arg, fn)                                                                        \
    if (!(arg)) {                                                                               \
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "%s: " #arg " is NULL", fn);                 \
        END(FMU_ERROR);                                                                         \
    }

/* file:///path or file:/path -> /path (percent-decoded) */
static char *uri_to_path(const char *uri)
{
    if (!uri) return NULL;
    const char *p = uri;
    if (strncmp(p, "file://", 7) == 0) {
        p += 7;
        if (strncmp(p, "localhost/", 10) == 0) p += 9;
    } else if (strncmp(p, "file:", 5) == 0) {
        p += 5;
    }
    char *out = malloc(strlen(p) + 1), *o = out;
    if (!out) return NULL;
    for (; *p; ++p) {
        if (p[0] == '%' && p[1] && p[2]) {
            char hex[3] = {p[1], p[2], 0};
            *o++ = (char)strtol(hex, NULL, 16);
            p += 2;
        } else {
            *o++ = *p;
        }
    }
    *o = '\0';
#if defined(_WIN32)
    /* file:///C:/dir -> C:/dir (a drive letter after the URI's path slash) */
    if (out[0] == '/' && out[1] && out[2] == ':') memmove(out, out + 1, strlen(out));
#endif
    size_t len = strlen(out);
    while (len > 1 && out[len - 1] == '/') out[--len] = '\0';
    return out;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories, const fmi2String categories[])
{
    BEGIN("fmi2SetDebugLogging", CALL_ANY);
    fmu_set_logging(fi, loggingOn, nCategories, categories);
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    (void)visible;
    if (!functions || !functions->logger) return NULL;
    fmi2_env *env = calloc(1, sizeof *env);
    if (!env) return NULL;
    env->cb = *functions;
    env->name = malloc(strlen(instanceName ? instanceName : "") + 1);
    if (!env->name) { free(env); return NULL; }
    strcpy(env->name, instanceName ? instanceName : "");
    char msg[160]; /* every message goes out as ("%s", message) */
    if (fmuType != fmi2CoSimulation && fmuType != fmi2ModelExchange) {
        snprintf(msg, sizeof msg, "fmuType = %d is neither fmi2ModelExchange nor fmi2CoSimulation", (int)fmuType);
        functions->logger(functions->componentEnvironment, env->name, fmi2Error, "logStatusError", "%s", msg);
        free(env->name);
        free(env);
        return NULL;
    }
    char *dir = uri_to_path(fmuResourceLocation);
    fmu_instance *fi = fmu_instantiate(env->name, fmuGUID, dir, fmi2_logger, env, loggingOn);
    if (!fi) {
        /* fmu_instantiate logged only if logging was on: always report why */
        if (!loggingOn) {
            char why[4200];
            snprintf(why, sizeof why, "instantiation failed (resource location '%s')",
                     fmuResourceLocation ? fmuResourceLocation : "(null)");
            functions->logger(functions->componentEnvironment, env->name, fmi2Error, "logStatusError", "%s", why);
        }
        free(dir);
        free(env->name);
        free(env);
        return NULL;
    }
    free(dir);
    if (fmuType == fmi2ModelExchange && fi->controller) {
        functions->logger(functions->componentEnvironment, env->name, fmi2Error, "logStatusError", "%s",
                          "a controller FMU is Co-Simulation only: its law has no states to integrate");
        fmu_free(fi);
        free(env->name);
        free(env);
        return NULL;
    }
    fi->model_exchange = fmuType == fmi2ModelExchange;
    return fi;
}

void fmi2FreeInstance(fmi2Component c)
{
    fmu_instance *fi = (fmu_instance *)c;
    if (!fi) return;
    fmi2_env *env = fi->log_env;
    fmu_free(fi);
    if (env) { free(env->name); free(env); }
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    (void)stopTimeDefined; (void)stopTime;
    BEGIN("fmi2SetupExperiment", CALL_SETUP_EXPERIMENT);
    /* stored now, applied by fmi2EnterInitializationMode */
    fi->pending_tolerance_defined = toleranceDefined;
    fi->pending_tolerance = tolerance;
    fi->pending_start = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    BEGIN("fmi2EnterInitializationMode", CALL_ENTER_INIT);
    END(fmu_enter_initialization(fi, fi->pending_tolerance_defined, fi->pending_tolerance,
                                                fi->pending_start));
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    BEGIN("fmi2ExitInitializationMode", CALL_EXIT_INIT);
    END(fmu_exit_initialization(fi));
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    BEGIN("fmi2Terminate", CALL_TERMINATE);
    END(fmu_terminate(fi));
}

fmi2Status fmi2Reset(fmi2Component c)
{
    BEGIN("fmi2Reset", CALL_ANY);
    fi->pending_tolerance_defined = 0;
    fi->pending_start = 0.0;
    END(fmu_reset(fi));
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    BEGIN("fmi2GetReal", CALL_GET);
    END(fmu_get_real(fi, vr, nvr, value));
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    BEGIN("fmi2SetReal", CALL_SET);
    END(fmu_set_real(fi, vr, nvr, value));
}

/* FMI 2 reads and writes Integer and Enumeration variables through fmi2Get/SetInteger. */
static var_type int_kind(fmu_instance *fi, fmi2ValueReference vr, var_type t)
{
    const fmu_var *x = fmu_lookup(fi, vr);
    return t == VT_INT && x && x->type == VT_ENUM ? VT_ENUM : t;
}

static fmi2Status get_ints(fmu_instance *fi, const fmi2ValueReference vr[], size_t nvr, int value[], var_type t)
{
    if (!fmu_arrays_given(fi, "fmi2GetInteger/Boolean", nvr, vr, value)) return fmi2Error;
    for (size_t k = 0; k < nvr; ++k) {
        long long v = 0;
        const fmu_status st = fmu_get_int(fi, &vr[k], 1, &v, int_kind(fi, vr[k], t));
        if (st != FMU_OK) return (fmi2Status)st;
        value[k] = (int)v;
    }
    return fmi2OK;
}

static fmi2Status set_ints(fmu_instance *fi, const fmi2ValueReference vr[], size_t nvr, const int value[], var_type t)
{
    if (!fmu_arrays_given(fi, "fmi2SetInteger/Boolean", nvr, vr, value)) return fmi2Error;
    for (size_t k = 0; k < nvr; ++k) {
        const long long v = value[k];
        const fmu_status st = fmu_set_int(fi, &vr[k], 1, &v, int_kind(fi, vr[k], t));
        if (st != FMU_OK) return (fmi2Status)st;
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    BEGIN("fmi2GetInteger", CALL_GET);
    END(get_ints(fi, vr, nvr, value, VT_INT));
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    BEGIN("fmi2SetInteger", CALL_SET);
    END(set_ints(fi, vr, nvr, value, VT_INT));
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    BEGIN("fmi2GetBoolean", CALL_GET);
    END(get_ints(fi, vr, nvr, value, VT_BOOL));
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    BEGIN("fmi2SetBoolean", CALL_SET);
    END(set_ints(fi, vr, nvr, value, VT_BOOL));
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    (void)vr; (void)value;
    BEGIN("fmi2GetString", CALL_GET);
    if (nvr == 0) return fmi2OK;
    fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "fmi2GetString: this FMU has no String variables");
    END(FMU_ERROR);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    (void)vr; (void)value;
    BEGIN("fmi2SetString", CALL_SET);
    if (nvr == 0) return fmi2OK;
    fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "fmi2SetString: this FMU has no String variables");
    END(FMU_ERROR);
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    BEGIN("fmi2GetFMUstate", CALL_GET_STATE);
    END(fmu_get_state(fi, (fmu_saved **)FMUstate));
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    BEGIN("fmi2SetFMUstate", CALL_ANY);
    END(fmu_set_state(fi, (const fmu_saved *)FMUstate));
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    BEGIN("fmi2FreeFMUstate", CALL_ANY);
    if (FMUstate) { fmu_free_state(*FMUstate); *FMUstate = NULL; }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    (void)FMUstate;
    BEGIN("fmi2SerializedFMUstateSize", CALL_ANY);
    REQUIRE(size, "fmi2SerializedFMUstateSize");
    *size = fmu_state_size(fi);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    BEGIN("fmi2SerializeFMUstate", CALL_ANY);
    END(fmu_serialize(fi, FMUstate, (unsigned char *)serializedState, size));
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    BEGIN("fmi2DeSerializeFMUstate", CALL_ANY);
    END(fmu_deserialize(fi, (const unsigned char *)serializedState, size, (fmu_saved **)FMUstate));
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    BEGIN("fmi2GetDirectionalDerivative", CALL_DERIVATIVES);
    END(fmu_directional_derivative(fi, vUnknown_ref, nUnknown, vKnown_ref, nKnown, dvKnown, dvUnknown, 0));
}

/* ---- Model Exchange -------------------------------------------------------- */

fmi2Status fmi2EnterEventMode(fmi2Component c)
{
    BEGIN("fmi2EnterEventMode", CALL_ME_ENTER_EVENT);
    END(fmu_me_enter_event_mode(fi));
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo)
{
    BEGIN("fmi2NewDiscreteStates", CALL_ME_UPDATE);
    REQUIRE(eventInfo, "fmi2NewDiscreteStates");
    int changed = 0;
    const fmu_status st = fmu_me_update_discrete_states(fi, &changed);
    eventInfo->newDiscreteStatesNeeded = fmi2False; /* one pass settles the modes */
    eventInfo->terminateSimulation = fmi2False;
    eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
    eventInfo->valuesOfContinuousStatesChanged = changed ? fmi2True : fmi2False;
    eventInfo->nextEventTimeDefined = fmi2False; /* no time events */
    eventInfo->nextEventTime = 0.0;
    END(st);
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c)
{
    BEGIN("fmi2EnterContinuousTimeMode", CALL_ME_ENTER_CONTINUOUS);
    END(fmu_me_enter_continuous_mode(fi));
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    BEGIN("fmi2CompletedIntegratorStep", CALL_ME_COMPLETED);
    REQUIRE(enterEventMode, "fmi2CompletedIntegratorStep");
    REQUIRE(terminateSimulation, "fmi2CompletedIntegratorStep");
    int enter = 0;
    const fmu_status st = fmu_me_completed_step(fi, &enter);
    *enterEventMode = enter ? fmi2True : fmi2False;
    *terminateSimulation = fmi2False;
    END(st);
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time)
{
    BEGIN("fmi2SetTime", CALL_ME_SET_TIME);
    END(fmu_me_set_time(fi, time));
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx)
{
    BEGIN("fmi2SetContinuousStates", CALL_ME_SET_STATES);
    END(fmu_me_set_states(fi, x, nx));
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx)
{
    BEGIN("fmi2GetDerivatives", CALL_ME_GET);
    END(fmu_me_get_derivatives(fi, derivatives, nx));
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni)
{
    BEGIN("fmi2GetEventIndicators", CALL_ME_GET);
    END(fmu_me_get_event_indicators(fi, eventIndicators, ni));
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx)
{
    BEGIN("fmi2GetContinuousStates", CALL_ME_GET);
    END(fmu_me_get_states(fi, x, nx));
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx)
{
    BEGIN("fmi2GetNominalsOfContinuousStates", CALL_ME_GET);
    END(fmu_me_get_nominals(fi, x_nominal, nx));
}

/* ---- Co-Simulation ------------------------------------------------------- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    BEGIN("fmi2SetRealInputDerivatives", CALL_INPUT_DERIVATIVES);
    END(fmu_set_input_derivatives(fi, vr, nvr, order, value));
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    BEGIN("fmi2GetRealOutputDerivatives (maxOutputDerivativeOrder = 0)", CALL_NOT_PROVIDED);
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    BEGIN("fmi2DoStep", CALL_DO_STEP);
    END(fmu_do_step(fi, currentCommunicationPoint, communicationStepSize, &fi->last_successful_time));
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    BEGIN("fmi2CancelStep (doStep never returns fmi2Pending)", CALL_NOT_PROVIDED);
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    BEGIN("fmi2GetStatus", CALL_STATUS);
    REQUIRE(value, "fmi2GetStatus");
    if (s == fmi2DoStepStatus) { *value = fmi2OK; return fmi2OK; }
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    BEGIN("fmi2GetRealStatus", CALL_STATUS);
    REQUIRE(value, "fmi2GetRealStatus");
    if (s == fmi2LastSuccessfulTime) { *value = fi->last_successful_time; return fmi2OK; }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s;
    BEGIN("fmi2GetIntegerStatus", CALL_STATUS);
    REQUIRE(value, "fmi2GetIntegerStatus");
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    BEGIN("fmi2GetBooleanStatus", CALL_STATUS);
    REQUIRE(value, "fmi2GetBooleanStatus");
    if (s == fmi2Terminated) { *value = fmi2False; return fmi2OK; }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s;
    BEGIN("fmi2GetStringStatus", CALL_STATUS);
    REQUIRE(value, "fmi2GetStringStatus");
    return fmi2Discard;
}
