/* FMI 3.0 co-simulation interface of a trackcore native FMU (core: trackcore_core.c).
 *
 * Same rules as the FMI 2 wrapper: instance and phase checks, every argument validated
 * before anything changes, messages through the host's logMessage callback.  Every
 * function of fmi3Functions.h exists; the ones this FMU does not provide (model
 * exchange, scheduled execution, clocks, event mode, derivatives) return fmi3Error. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fmi3Functions.h"
#include "trackcore_core.h"

/* fmi3Int32 values go through the core's long; the value-reference type is uint32_t. */
typedef char tc_check_vr_type[sizeof(fmi3ValueReference) == sizeof(uint32_t) ? 1 : -1];

#define INST ((tc_instance *)instance)
#define REQUIRE(function, allowed)                                                    \
    do {                                                                              \
        if (!tc_valid(instance)) return fmi3Error;                                    \
        if (tc_check_phase(INST, (allowed), (function)) != TC_OK) return fmi3Error;  \
    } while (0)

static const char *const CATEGORIES[4] = {"logStatusError", "logStatusDiscard", "logStatusWarning", "logAll"};
static const unsigned SET_PHASES = TC_IN(TC_INSTANTIATED) | TC_IN(TC_INITIALIZATION) | TC_IN(TC_STEPPING);
static const unsigned GET_PHASES = TC_IN(TC_INITIALIZATION) | TC_IN(TC_STEPPING) | TC_IN(TC_TERMINATED);

static void logger3(const tc_instance *inst, int status, const char *category, const char *message) {
    char text[sizeof inst->message + 256];
    fmi3LogMessageCallback host = (fmi3LogMessageCallback)inst->host_logger;
    snprintf(text, sizeof text, "%.255s: %s", inst->name, message);
    host((fmi3InstanceEnvironment)inst->host_env, (fmi3Status)status, category, text);
}

static int check_count(tc_instance *inst, size_t nvr, size_t nValues, const char *function) {
    if (nValues == nvr) return TC_OK;
    tc_log(inst, TC_ERROR, "%s: %lu values for %lu value references (every variable of this FMU is a scalar); "
           "call refused", function, (unsigned long)nValues, (unsigned long)nvr);
    return TC_ERROR;
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    REQUIRE("fmi3SetDebugLogging", TC_ANY_PHASE);
    return (fmi3Status)tc_set_debug_logging(INST, loggingOn, nCategories, categories, CATEGORIES,
                                            "fmi3SetDebugLogging");
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    /* the model is compiled in (no resources needed); the FMU has no events, no early
     * return and no intermediate update, so those arguments change nothing */
    (void)resourcePath; (void)visible; (void)eventModeUsed; (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables; (void)nRequiredIntermediateVariables; (void)intermediateUpdate;
    return (fmi3Instance)tc_instantiate(&tc_model_data, instanceName, instantiationToken,
                                        logMessage != NULL ? logger3 : NULL, (tc_function)logMessage,
                                        instanceEnvironment, loggingOn, 1, NULL, NULL, "fmi3InstantiateCoSimulation");
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)instantiationToken; (void)resourcePath; (void)visible;
    if (logMessage != NULL && loggingOn)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateModelExchange: this FMU implements co-simulation only; not instantiated");
    (void)instanceName;
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage != NULL && loggingOn)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: this FMU implements co-simulation only; not instantiated");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) {
    if (tc_valid(instance)) tc_free_instance(INST);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    (void)toleranceDefined; (void)tolerance;
    REQUIRE("fmi3EnterInitializationMode", TC_IN(TC_INSTANTIATED));
    if (stopTimeDefined && !(stopTime >= startTime)) {
        tc_log(INST, TC_ERROR, "fmi3EnterInitializationMode: stop time %g s before start time %g s; call refused",
               stopTime, startTime);
        return fmi3Error;
    }
    return (fmi3Status)tc_enter_initialization(INST, startTime, "fmi3EnterInitializationMode");
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    REQUIRE("fmi3ExitInitializationMode", TC_IN(TC_INITIALIZATION));
    return (fmi3Status)tc_exit_initialization(INST, "fmi3ExitInitializationMode");
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    REQUIRE("fmi3Terminate", TC_IN(TC_STEPPING));
    return (fmi3Status)tc_terminate(INST, "fmi3Terminate");
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    REQUIRE("fmi3Reset", TC_ANY_PHASE);
    return (fmi3Status)tc_reset(INST, "fmi3Reset");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime) {
    int status;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!tc_valid(instance)) return fmi3Error;
    status = tc_do_step(INST, currentCommunicationPoint, communicationStepSize, "fmi3DoStep");
    if (eventHandlingNeeded != NULL) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation != NULL) *terminateSimulation = fmi3False;
    if (earlyReturn != NULL) *earlyReturn = fmi3False;
    if (lastSuccessfulTime != NULL) *lastSuccessfulTime = INST->time;
    return (fmi3Status)status;
}

/* ------------------------------------------------------------------ values */

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          fmi3Float64 values[], size_t nValues) {
    size_t k;
    REQUIRE("fmi3GetFloat64", GET_PHASES);
    if (check_count(INST, nValueReferences, nValues, "fmi3GetFloat64") != TC_OK ||
        tc_check_references(INST, valueReferences, nValueReferences, values, TC_REAL, "fmi3GetFloat64") != TC_OK)
        return fmi3Error;
    for (k = 0; k < nValueReferences; k++)
        tc_get_value(INST, valueReferences[k], TC_REAL, &values[k], NULL, NULL, "fmi3GetFloat64");
    return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Int32 values[], size_t nValues) {
    size_t k;
    REQUIRE("fmi3GetInt32", GET_PHASES);
    if (check_count(INST, nValueReferences, nValues, "fmi3GetInt32") != TC_OK ||
        tc_check_references(INST, valueReferences, nValueReferences, values, TC_INTEGER, "fmi3GetInt32") != TC_OK)
        return fmi3Error;
    for (k = 0; k < nValueReferences; k++) {
        long i = 0;
        tc_get_value(INST, valueReferences[k], TC_INTEGER, NULL, &i, NULL, "fmi3GetInt32");
        values[k] = (fmi3Int32)i;
    }
    return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          fmi3Boolean values[], size_t nValues) {
    size_t k;
    REQUIRE("fmi3GetBoolean", GET_PHASES);
    if (check_count(INST, nValueReferences, nValues, "fmi3GetBoolean") != TC_OK ||
        tc_check_references(INST, valueReferences, nValueReferences, values, TC_BOOLEAN, "fmi3GetBoolean") != TC_OK)
        return fmi3Error;
    for (k = 0; k < nValueReferences; k++) {
        long i = 0;
        tc_get_value(INST, valueReferences[k], TC_BOOLEAN, NULL, &i, NULL, "fmi3GetBoolean");
        values[k] = i ? fmi3True : fmi3False;
    }
    return fmi3OK;
}

fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         fmi3String values[], size_t nValues) {
    size_t k;
    REQUIRE("fmi3GetString", GET_PHASES);
    if (check_count(INST, nValueReferences, nValues, "fmi3GetString") != TC_OK ||
        tc_check_references(INST, valueReferences, nValueReferences, values, TC_STRING, "fmi3GetString") != TC_OK)
        return fmi3Error;
    for (k = 0; k < nValueReferences; k++)
        tc_get_value(INST, valueReferences[k], TC_STRING, NULL, NULL, &values[k], "fmi3GetString");
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          const fmi3Float64 values[], size_t nValues) {
    size_t k;
    REQUIRE("fmi3SetFloat64", SET_PHASES);
    if (check_count(INST, nValueReferences, nValues, "fmi3SetFloat64") != TC_OK ||
        tc_check_references(INST, valueReferences, nValueReferences, values, TC_REAL, "fmi3SetFloat64") != TC_OK)
        return fmi3Error;
    for (k = 0; k < nValueReferences; k++)
        if (tc_set_value(INST, valueReferences[k], TC_REAL, values[k], 0, NULL, 0, "fmi3SetFloat64") != TC_OK)
            return fmi3Error;
    for (k = 0; k < nValueReferences; k++)
        tc_set_value(INST, valueReferences[k], TC_REAL, values[k], 0, NULL, 1, "fmi3SetFloat64");
    return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Int32 values[], size_t nValues) {
    size_t k;
    REQUIRE("fmi3SetInt32", SET_PHASES);
    if (check_count(INST, nValueReferences, nValues, "fmi3SetInt32") != TC_OK ||
        tc_check_references(INST, valueReferences, nValueReferences, values, TC_INTEGER, "fmi3SetInt32") != TC_OK)
        return fmi3Error;
    for (k = 0; k < nValueReferences; k++)
        if (tc_set_value(INST, valueReferences[k], TC_INTEGER, 0.0, values[k], NULL, 0, "fmi3SetInt32") != TC_OK)
            return fmi3Error;
    return fmi3OK; /* integers are fixed parameters: nothing to apply */
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          const fmi3Boolean values[], size_t nValues) {
    size_t k;
    REQUIRE("fmi3SetBoolean", SET_PHASES);
    if (check_count(INST, nValueReferences, nValues, "fmi3SetBoolean") != TC_OK ||
        tc_check_references(INST, valueReferences, nValueReferences, values, TC_BOOLEAN, "fmi3SetBoolean") != TC_OK)
        return fmi3Error;
    for (k = 0; k < nValueReferences; k++)
        if (tc_set_value(INST, valueReferences[k], TC_BOOLEAN, 0.0, values[k] ? 1 : 0, NULL, 0, "fmi3SetBoolean") !=
            TC_OK)
            return fmi3Error;
    return fmi3OK;
}

fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const fmi3String values[], size_t nValues) {
    size_t k;
    REQUIRE("fmi3SetString", SET_PHASES);
    if (check_count(INST, nValueReferences, nValues, "fmi3SetString") != TC_OK ||
        tc_check_references(INST, valueReferences, nValueReferences, values, TC_STRING, "fmi3SetString") != TC_OK)
        return fmi3Error;
    for (k = 0; k < nValueReferences; k++)
        if (tc_set_value(INST, valueReferences[k], TC_STRING, 0.0, 0, values[k], 0, "fmi3SetString") != TC_OK)
            return fmi3Error;
    return fmi3OK;
}

/* Types this FMU has no variables of: an empty call is fine, any reference is unknown. */
static fmi3Status no_variables(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t n,
                               const char *function, const char *type) {
    if (!tc_valid(instance)) return fmi3Error;
    if (n == 0) return fmi3OK;
    tc_log(INST, TC_ERROR, "%s: this FMU has no %s variables (value reference %lu); call refused", function, type,
           valueReferences != NULL ? (unsigned long)valueReferences[0] : 0ul);
    return fmi3Error;
}

#define NO_VARIABLES(NAME, TYPE, CTYPE, CONST)                                                                     \
    fmi3Status NAME(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,   \
                    CONST CTYPE values[], size_t nValues) {                                                        \
        (void)values; (void)nValues;                                                                               \
        return no_variables(instance, valueReferences, nValueReferences, #NAME, TYPE);                             \
    }

NO_VARIABLES(fmi3GetFloat32, "Float32", fmi3Float32, )
NO_VARIABLES(fmi3GetInt8, "Int8", fmi3Int8, )
NO_VARIABLES(fmi3GetUInt8, "UInt8", fmi3UInt8, )
NO_VARIABLES(fmi3GetInt16, "Int16", fmi3Int16, )
NO_VARIABLES(fmi3GetUInt16, "UInt16", fmi3UInt16, )
NO_VARIABLES(fmi3GetUInt32, "UInt32", fmi3UInt32, )
NO_VARIABLES(fmi3GetInt64, "Int64", fmi3Int64, )
NO_VARIABLES(fmi3GetUInt64, "UInt64", fmi3UInt64, )
NO_VARIABLES(fmi3SetFloat32, "Float32", fmi3Float32, const)
NO_VARIABLES(fmi3SetInt8, "Int8", fmi3Int8, const)
NO_VARIABLES(fmi3SetUInt8, "UInt8", fmi3UInt8, const)
NO_VARIABLES(fmi3SetInt16, "Int16", fmi3Int16, const)
NO_VARIABLES(fmi3SetUInt16, "UInt16", fmi3UInt16, const)
NO_VARIABLES(fmi3SetUInt32, "UInt32", fmi3UInt32, const)
NO_VARIABLES(fmi3SetInt64, "Int64", fmi3Int64, const)
NO_VARIABLES(fmi3SetUInt64, "UInt64", fmi3UInt64, const)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    (void)valueSizes; (void)values; (void)nValues;
    return no_variables(instance, valueReferences, nValueReferences, "fmi3GetBinary", "Binary");
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    (void)valueSizes; (void)values; (void)nValues;
    return no_variables(instance, valueReferences, nValueReferences, "fmi3SetBinary", "Binary");
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Clock values[]) {
    (void)values;
    return no_variables(instance, valueReferences, nValueReferences, "fmi3GetClock", "Clock");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Clock values[]) {
    (void)values;
    return no_variables(instance, valueReferences, nValueReferences, "fmi3SetClock", "Clock");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[]) {
    (void)intervals; (void)qualifiers;
    return no_variables(instance, valueReferences, nValueReferences, "fmi3GetIntervalDecimal", "Clock");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    (void)counters; (void)resolutions; (void)qualifiers;
    return no_variables(instance, valueReferences, nValueReferences, "fmi3GetIntervalFraction", "Clock");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[]) {
    (void)shifts;
    return no_variables(instance, valueReferences, nValueReferences, "fmi3GetShiftDecimal", "Clock");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)counters; (void)resolutions;
    return no_variables(instance, valueReferences, nValueReferences, "fmi3GetShiftFraction", "Clock");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[]) {
    (void)intervals;
    return no_variables(instance, valueReferences, nValueReferences, "fmi3SetIntervalDecimal", "Clock");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[]) {
    (void)counters; (void)resolutions;
    return no_variables(instance, valueReferences, nValueReferences, "fmi3SetIntervalFraction", "Clock");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[]) {
    (void)shifts;
    return no_variables(instance, valueReferences, nValueReferences, "fmi3SetShiftDecimal", "Clock");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[]) {
    (void)counters; (void)resolutions;
    return no_variables(instance, valueReferences, nValueReferences, "fmi3SetShiftFraction", "Clock");
}

/* ------------------------------------------------------------------ FMU state */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    REQUIRE("fmi3GetFMUState", TC_ANY_PHASE);
    return (fmi3Status)tc_get_state(INST, FMUState, "fmi3GetFMUState");
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    REQUIRE("fmi3SetFMUState", TC_ANY_PHASE);
    return (fmi3Status)tc_set_state(INST, FMUState, "fmi3SetFMUState");
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    REQUIRE("fmi3FreeFMUState", TC_ANY_PHASE);
    return (fmi3Status)tc_free_state(INST, FMUState, "fmi3FreeFMUState");
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    REQUIRE("fmi3SerializedFMUStateSize", TC_ANY_PHASE);
    return (fmi3Status)tc_serialized_state_size(INST, FMUState, size, "fmi3SerializedFMUStateSize");
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size) {
    REQUIRE("fmi3SerializeFMUState", TC_ANY_PHASE);
    return (fmi3Status)tc_serialize_state(INST, FMUState, serializedState, size, "fmi3SerializeFMUState");
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    REQUIRE("fmi3DeserializeFMUState", TC_ANY_PHASE);
    return (fmi3Status)tc_deserialize_state(INST, serializedState, size, FMUState, "fmi3DeserializeFMUState");
}

/* ------------------------------------------------------------------ not provided */

#define REFUSE(function, reason) return (fmi3Status)tc_unsupported(instance, function, reason "; call refused")
#define NOT_ME "this FMU implements co-simulation only"
#define NO_EVENTS "this FMU has no event mode (hasEventMode=false)"

fmi3Status fmi3EnterEventMode(fmi3Instance instance) { REFUSE("fmi3EnterEventMode", NO_EVENTS); }

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference; (void)nDependencies;
    REFUSE("fmi3GetNumberOfVariableDependencies", "providesPerElementDependencies=false");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents;
    (void)dependencyKinds; (void)nDependencies;
    REFUSE("fmi3GetVariableDependencies", "providesPerElementDependencies=false");
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    REFUSE("fmi3GetDirectionalDerivative", "providesDirectionalDerivatives=false");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    REFUSE("fmi3GetAdjointDerivative", "providesAdjointDerivatives=false");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    REFUSE("fmi3EnterConfigurationMode", "this FMU has no structural parameters: its parameters are fixed at export");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    REFUSE("fmi3ExitConfigurationMode", "this FMU has no configuration mode");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) { REFUSE("fmi3EvaluateDiscreteStates", NO_EVENTS); }

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    (void)discreteStatesNeedUpdate; (void)terminateSimulation; (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged; (void)nextEventTimeDefined; (void)nextEventTime;
    REFUSE("fmi3UpdateDiscreteStates", NO_EVENTS);
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) { REFUSE("fmi3EnterContinuousTimeMode", NOT_ME); }

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    REFUSE("fmi3CompletedIntegratorStep", NOT_ME);
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    (void)time;
    REFUSE("fmi3SetTime", NOT_ME);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    (void)continuousStates; (void)nContinuousStates;
    REFUSE("fmi3SetContinuousStates", NOT_ME);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
    (void)derivatives; (void)nContinuousStates;
    REFUSE("fmi3GetContinuousStateDerivatives", NOT_ME);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators) {
    (void)eventIndicators; (void)nEventIndicators;
    REFUSE("fmi3GetEventIndicators", NOT_ME);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates) {
    (void)continuousStates; (void)nContinuousStates;
    REFUSE("fmi3GetContinuousStates", NOT_ME);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates) {
    (void)nominals; (void)nContinuousStates;
    REFUSE("fmi3GetNominalsOfContinuousStates", NOT_ME);
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    (void)nEventIndicators;
    REFUSE("fmi3GetNumberOfEventIndicators", NOT_ME);
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    (void)nContinuousStates;
    REFUSE("fmi3GetNumberOfContinuousStates", NOT_ME);
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance) { REFUSE("fmi3EnterStepMode", NO_EVENTS); }

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues) {
    (void)valueReferences; (void)nValueReferences; (void)orders; (void)values; (void)nValues;
    REFUSE("fmi3GetOutputDerivatives", "maxOutputDerivativeOrder=0");
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference; (void)activationTime;
    REFUSE("fmi3ActivateModelPartition", "this FMU implements co-simulation only");
}
