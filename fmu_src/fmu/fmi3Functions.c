/*
 * fmi3Functions.c: the FMI 3.0 Co-Simulation and Model Exchange interfaces, a thin layer over instance.c
 * and model_exchange.c. Variables are scalars with the same flat names and value references as in FMI 2.
 * Scheduled Execution is not provided: its entry points refuse.
 */
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "instance.h"

typedef struct {
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
} fmi3_env;

static void fmi3_logger(void *env, int status, const char *category, const char *message)
{
    fmi3_env *e = env;
    if (e && e->log) e->log(e->env, (fmi3Status)status, category, message);
}

/* Every function: the instance, the call logged, and the state table (call_sequence.c) consulted.
 * END: an Error puts the instance in the error state. */
#define BEGIN(fn, call)                                                     \
    fmu_instance *fi = (fmu_instance *)instance;                            \
    if (!fi) return fmi3Error;                                              \
    fmu_log(fi, FMU_OK, LOG_CALLS, "%s", fn);                              \
    if (!fmu_allowed(fi, call, fn)) return fmi3Error
#define END(status) return (fmi3Status)fmu_done(fi, (fmu_status)(status))
#define REQUIRE(arg, fn)                                                                        \
    if (!(arg)) {                                                                               \
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "%s: " #arg " is NULL", fn);                  \
        END(FMU_ERROR);                                                                         \
    }
/* A function this Co-Simulation FMU does not provide (Model Exchange, Event Mode, clocks, ...). */
#define NOT_PROVIDED(fn)                                                    \
    BEGIN(fn, CALL_NOT_PROVIDED);                                           \
    return fmi3Error

static fmi3Status unsupported(fmu_instance *fi, const char *fn)
{
    fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "%s is not supported by this Co-Simulation FMU", fn);
    return (fmi3Status)fmu_done(fi, FMU_ERROR);
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    BEGIN("fmi3SetDebugLogging", CALL_ANY);
    fmu_set_logging(fi, loggingOn, nCategories, categories);
    return fmi3OK;
}

static fmu_instance *instantiate(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                                 fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                 fmi3LogMessageCallback logMessage, int model_exchange)
{
    fmi3_env *env = calloc(1, sizeof *env);
    if (!env) return NULL;
    env->env = instanceEnvironment;
    env->log = logMessage;
    char *dir = NULL;
    if (resourcePath) {
        dir = malloc(strlen(resourcePath) + 1);
        if (!dir) { free(env); return NULL; }
        strcpy(dir, resourcePath);
        size_t len = strlen(dir);
        while (len > 1 && dir[len - 1] == '/') dir[--len] = '\0';
    }
    fmu_instance *fi = fmu_instantiate(instanceName, instantiationToken, dir, fmi3_logger, env, loggingOn);
    free(dir);
    if (!fi) {
        if (logMessage && !loggingOn)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError", "instantiation failed (see resourcePath)");
        free(env);
        return NULL;
    }
    fi->fmi_version = 3;
    if (model_exchange && fi->controller) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "a controller FMU is Co-Simulation only: its law has no states to integrate");
        fmu_free(fi);
        free(env);
        return NULL;
    }
    fi->model_exchange = model_exchange;
    return fi;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage)
{
    (void)visible;
    return instantiate(instanceName, instantiationToken, resourcePath, loggingOn, instanceEnvironment, logMessage, 1);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    (void)instantiationToken; (void)visible; (void)earlyReturnAllowed; (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables; (void)intermediateUpdate;
    if (eventModeUsed) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "event mode is not supported (hasEventMode = false): friction events are handled inside doStep");
        return NULL;
    }
    return instantiate(instanceName, instantiationToken, resourcePath, loggingOn, instanceEnvironment, logMessage, 0);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError", "Scheduled Execution is not provided");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance)
{
    fmu_instance *fi = (fmu_instance *)instance;
    if (!fi) return;
    void *env = fi->log_env;
    fmu_free(fi);
    free(env);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    (void)stopTimeDefined; (void)stopTime;
    BEGIN("fmi3EnterInitializationMode", CALL_ENTER_INIT);
    END(fmu_enter_initialization(fi, toleranceDefined, tolerance, startTime));
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    BEGIN("fmi3ExitInitializationMode", CALL_EXIT_INIT);
    END(fmu_exit_initialization(fi));
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    BEGIN("fmi3EnterEventMode", CALL_ME_ENTER_EVENT); /* Model Exchange; Co-Simulation: hasEventMode = false */
    END(fmu_me_enter_event_mode(fi));
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    BEGIN("fmi3Terminate", CALL_TERMINATE);
    END(fmu_terminate(fi));
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    BEGIN("fmi3Reset", CALL_ANY);
    END(fmu_reset(fi));
}

/* ---- getters and setters ---------------------------------------------------- */

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues)
{
    BEGIN("fmi3GetFloat64", CALL_GET);
    if (nValues != nvr) return unsupported(fi, "fmi3GetFloat64 with arrays (nValues != nValueReferences)");
    END(fmu_get_real(fi, vr, nvr, values));
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 values[],
                          size_t nValues)
{
    BEGIN("fmi3SetFloat64", CALL_SET);
    if (nValues != nvr) return unsupported(fi, "fmi3SetFloat64 with arrays (nValues != nValueReferences)");
    END(fmu_set_real(fi, vr, nvr, values));
}

static fmi3Status get_typed(fmu_instance *fi, const fmi3ValueReference vr[], size_t nvr, size_t nValues,
                            var_type t, void *out, int kind)
{
    if (nValues != nvr) return unsupported(fi, "array variables");
    if (!fmu_arrays_given(fi, "fmi3Get", nvr, vr, out)) return (fmi3Status)fmu_done(fi, FMU_ERROR);
    for (size_t k = 0; k < nvr; ++k) {
        long long v;
        const fmu_status st = fmu_get_int(fi, &vr[k], 1, &v, t);
        if (st != FMU_OK) return (fmi3Status)st; /* END: the error state */
        if (kind == 32) ((fmi3Int32 *)out)[k] = (fmi3Int32)v;
        else if (kind == 64) ((fmi3Int64 *)out)[k] = (fmi3Int64)v;
        else ((fmi3Boolean *)out)[k] = v != 0;
    }
    return fmi3OK;
}

static fmi3Status set_typed(fmu_instance *fi, const fmi3ValueReference vr[], size_t nvr, size_t nValues,
                            var_type t, const void *in, int kind)
{
    if (nValues != nvr) return unsupported(fi, "array variables");
    if (!fmu_arrays_given(fi, "fmi3Set", nvr, vr, in)) return (fmi3Status)fmu_done(fi, FMU_ERROR);
    for (size_t k = 0; k < nvr; ++k) {
        const long long v = kind == 32 ? ((const fmi3Int32 *)in)[k]
                            : kind == 64 ? ((const fmi3Int64 *)in)[k] : ((const fmi3Boolean *)in)[k];
        const fmu_status st = fmu_set_int(fi, &vr[k], 1, &v, t);
        if (st != FMU_OK) return (fmi3Status)st; /* END: the error state */
    }
    return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 values[],
                        size_t nValues)
{
    BEGIN("fmi3GetInt32", CALL_GET);
    END(get_typed(fi, vr, nvr, nValues, VT_INT, values, 32));
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 values[],
                        size_t nValues)
{
    BEGIN("fmi3SetInt32", CALL_SET);
    END(set_typed(fi, vr, nvr, nValues, VT_INT, values, 32));
}

/* Enumerations are accessed as Int64 in FMI 3. */
fmi3Status fmi3GetInt64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Int64 values[],
                        size_t nValues)
{
    BEGIN("fmi3GetInt64", CALL_GET);
    END(get_typed(fi, vr, nvr, nValues, VT_ENUM, values, 64));
}

fmi3Status fmi3SetInt64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Int64 values[],
                        size_t nValues)
{
    BEGIN("fmi3SetInt64", CALL_SET);
    END(set_typed(fi, vr, nvr, nValues, VT_ENUM, values, 64));
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Boolean values[],
                          size_t nValues)
{
    BEGIN("fmi3GetBoolean", CALL_GET);
    END(get_typed(fi, vr, nvr, nValues, VT_BOOL, values, 1));
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Boolean values[],
                          size_t nValues)
{
    BEGIN("fmi3SetBoolean", CALL_SET);
    END(set_typed(fi, vr, nvr, nValues, VT_BOOL, values, 1));
}

/* Types this FMU has no variables of: any value reference is refused (none is an error). */
#define NO_VARIABLES(Name, Type, Const)                                                                    \
    fmi3Status fmi3Get##Name(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,             \
                             Type values[], size_t nValues)                                               \
    {                                                                                                      \
        (void)vr; (void)values; (void)nValues;                                                             \
        BEGIN("fmi3Get" #Name, CALL_GET);                                                                  \
        return nvr ? unsupported(fi, "fmi3Get" #Name " (no such variables)") : fmi3OK;                     \
    }                                                                                                      \
    fmi3Status fmi3Set##Name(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,             \
                             Const Type values[], size_t nValues)                                          \
    {                                                                                                      \
        (void)vr; (void)values; (void)nValues;                                                             \
        BEGIN("fmi3Set" #Name, CALL_SET);                                                                  \
        return nvr ? unsupported(fi, "fmi3Set" #Name " (no such variables)") : fmi3OK;                     \
    }

NO_VARIABLES(Float32, fmi3Float32, const)
NO_VARIABLES(Int8, fmi3Int8, const)
NO_VARIABLES(UInt8, fmi3UInt8, const)
NO_VARIABLES(Int16, fmi3Int16, const)
NO_VARIABLES(UInt16, fmi3UInt16, const)
NO_VARIABLES(UInt32, fmi3UInt32, const)
NO_VARIABLES(UInt64, fmi3UInt64, const)
NO_VARIABLES(String, fmi3String, const)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues)
{
    (void)vr; (void)valueSizes; (void)values; (void)nValues;
    BEGIN("fmi3GetBinary", CALL_GET);
    return nvr ? unsupported(fi, "fmi3GetBinary (no such variables)") : fmi3OK;
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues)
{
    (void)vr; (void)valueSizes; (void)values; (void)nValues;
    BEGIN("fmi3SetBinary", CALL_SET);
    return nvr ? unsupported(fi, "fmi3SetBinary (no such variables)") : fmi3OK;
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[])
{
    (void)vr; (void)values;
    (void)nvr;
    NOT_PROVIDED("fmi3GetClock (no clocks)");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[])
{
    (void)vr; (void)values;
    (void)nvr;
    NOT_PROVIDED("fmi3SetClock (no clocks)");
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference vr, size_t *n)
{
    (void)vr; (void)n;
    NOT_PROVIDED("fmi3GetNumberOfVariableDependencies (see ModelStructure)");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies)
{
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents;
    (void)dependencyKinds; (void)nDependencies;
    NOT_PROVIDED("fmi3GetVariableDependencies (see ModelStructure)");
}

/* ---- FMU state ----------------------------------------------------------------- */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    BEGIN("fmi3GetFMUState", CALL_GET_STATE);
    END(fmu_get_state(fi, (fmu_saved **)FMUState));
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    BEGIN("fmi3SetFMUState", CALL_ANY);
    END(fmu_set_state(fi, (const fmu_saved *)FMUState));
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    BEGIN("fmi3FreeFMUState", CALL_ANY);
    if (FMUState) { fmu_free_state(*FMUState); *FMUState = NULL; }
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    (void)FMUState;
    BEGIN("fmi3SerializedFMUStateSize", CALL_ANY);
    REQUIRE(size, "fmi3SerializedFMUStateSize");
    *size = fmu_state_size(fi);
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size)
{
    BEGIN("fmi3SerializeFMUState", CALL_ANY);
    END(fmu_serialize(fi, FMUState, serializedState, size));
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState)
{
    BEGIN("fmi3DeserializeFMUState", CALL_ANY);
    END(fmu_deserialize(fi, serializedState, size, (fmu_saved **)FMUState));
}

/* ---- not provided ------------------------------------------------------------ */

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    BEGIN("fmi3GetDirectionalDerivative", CALL_DERIVATIVES);
    if (nSeed != nKnowns || nSensitivity != nUnknowns) { /* scalar variables: one value each */
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "fmi3GetDirectionalDerivative: nSeed = %llu for %llu knowns, "
                "nSensitivity = %llu for %llu unknowns", (unsigned long long)nSeed, (unsigned long long)nKnowns,
                (unsigned long long)nSensitivity, (unsigned long long)nUnknowns);
        END(FMU_ERROR);
    }
    END(fmu_directional_derivative(fi, unknowns, nUnknowns, knowns, nKnowns, seed, sensitivity, 0));
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    BEGIN("fmi3GetAdjointDerivative", CALL_DERIVATIVES);
    if (nSeed != nUnknowns || nSensitivity != nKnowns) {
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "fmi3GetAdjointDerivative: nSeed = %llu for %llu unknowns, "
                "nSensitivity = %llu for %llu knowns", (unsigned long long)nSeed, (unsigned long long)nUnknowns,
                (unsigned long long)nSensitivity, (unsigned long long)nKnowns);
        END(FMU_ERROR);
    }
    END(fmu_directional_derivative(fi, unknowns, nUnknowns, knowns, nKnowns, seed, sensitivity, 1));
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) { NOT_PROVIDED("fmi3EnterConfigurationMode"); }
fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) { NOT_PROVIDED("fmi3ExitConfigurationMode"); }

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
{
    (void)vr; (void)nvr; (void)intervals; (void)qualifiers;
    NOT_PROVIDED("fmi3GetIntervalDecimal");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions; (void)qualifiers;
    NOT_PROVIDED("fmi3GetIntervalFraction");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 shifts[])
{
    (void)vr; (void)nvr; (void)shifts;
    NOT_PROVIDED("fmi3GetShiftDecimal");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    NOT_PROVIDED("fmi3GetShiftFraction");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[])
{
    (void)vr; (void)nvr; (void)intervals;
    NOT_PROVIDED("fmi3SetIntervalDecimal");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    NOT_PROVIDED("fmi3SetIntervalFraction");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[])
{
    (void)vr; (void)nvr; (void)shifts;
    NOT_PROVIDED("fmi3SetShiftDecimal");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    NOT_PROVIDED("fmi3SetShiftFraction");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) { NOT_PROVIDED("fmi3EvaluateDiscreteStates"); }

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime)
{
    BEGIN("fmi3UpdateDiscreteStates", CALL_ME_UPDATE);
    int changed = 0;
    const fmu_status st = fmu_me_update_discrete_states(fi, &changed);
    /* one pass settles the modes; no time events */
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (nominalsOfContinuousStatesChanged) *nominalsOfContinuousStatesChanged = fmi3False;
    if (valuesOfContinuousStatesChanged) *valuesOfContinuousStatesChanged = changed ? fmi3True : fmi3False;
    if (nextEventTimeDefined) *nextEventTimeDefined = fmi3False;
    if (nextEventTime) *nextEventTime = 0.0;
    END(st);
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance)
{
    BEGIN("fmi3EnterContinuousTimeMode", CALL_ME_ENTER_CONTINUOUS);
    END(fmu_me_enter_continuous_mode(fi));
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    BEGIN("fmi3CompletedIntegratorStep", CALL_ME_COMPLETED);
    REQUIRE(enterEventMode, "fmi3CompletedIntegratorStep");
    REQUIRE(terminateSimulation, "fmi3CompletedIntegratorStep");
    int enter = 0;
    const fmu_status st = fmu_me_completed_step(fi, &enter);
    *enterEventMode = enter ? fmi3True : fmi3False;
    *terminateSimulation = fmi3False;
    END(st);
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    BEGIN("fmi3SetTime", CALL_ME_SET_TIME);
    END(fmu_me_set_time(fi, time));
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 x[], size_t nx)
{
    BEGIN("fmi3SetContinuousStates", CALL_ME_SET_STATES);
    END(fmu_me_set_states(fi, x, nx));
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[], size_t nx)
{
    BEGIN("fmi3GetContinuousStateDerivatives", CALL_ME_GET);
    END(fmu_me_get_derivatives(fi, derivatives, nx));
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t ni)
{
    BEGIN("fmi3GetEventIndicators", CALL_ME_GET);
    END(fmu_me_get_event_indicators(fi, eventIndicators, ni));
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 x[], size_t nx)
{
    BEGIN("fmi3GetContinuousStates", CALL_ME_GET);
    END(fmu_me_get_states(fi, x, nx));
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t nx)
{
    BEGIN("fmi3GetNominalsOfContinuousStates", CALL_ME_GET);
    END(fmu_me_get_nominals(fi, nominals, nx));
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *n)
{
    BEGIN("fmi3GetNumberOfEventIndicators", CALL_ANY);
    REQUIRE(n, "fmi3GetNumberOfEventIndicators");
    *n = fi->controller ? 0 : FMU_ME_INDICATORS(fi);
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *n)
{
    BEGIN("fmi3GetNumberOfContinuousStates", CALL_ANY);
    REQUIRE(n, "fmi3GetNumberOfContinuousStates");
    *n = fi->controller ? 0 : FMU_ME_STATES(fi);
    return fmi3OK;
}

/* ---- Co-Simulation ------------------------------------------------------------- */

fmi3Status fmi3EnterStepMode(fmi3Instance instance) { NOT_PROVIDED("fmi3EnterStepMode"); }

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues)
{
    (void)vr; (void)nvr; (void)orders; (void)values; (void)nValues;
    NOT_PROVIDED("fmi3GetOutputDerivatives (maxOutputDerivativeOrder = 0)");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    BEGIN("fmi3DoStep", CALL_DO_STEP);
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    double last = fi->time;
    const fmu_status st = fmu_do_step(fi, currentCommunicationPoint, communicationStepSize, &last);
    if (lastSuccessfulTime) *lastSuccessfulTime = last;
    END(st);
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{
    (void)clockReference; (void)activationTime;
    NOT_PROVIDED("fmi3ActivateModelPartition");
}
