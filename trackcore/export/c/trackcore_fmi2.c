/* FMI 2.0 co-simulation interface of a trackcore native FMU (core: trackcore_core.c).
 *
 * Every function checks its instance and the state-machine phase, validates all its
 * arguments before changing anything, and reports through the host's logger.  Model
 * exchange functions exist (some importers look every symbol up) and return fmi2Error. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"
#include "trackcore_core.h"

#define INST ((tc_instance *)c)
#define REQUIRE(function, allowed)                                               \
    do {                                                                         \
        if (!tc_valid(c)) return fmi2Error;                                      \
        if (tc_check_phase(INST, (allowed), (function)) != TC_OK) return fmi2Error; \
    } while (0)

static const char *const CATEGORIES[4] = {"logStatusError", "logStatusDiscard", "logStatusWarning", "logAll"};
static const unsigned SET_PHASES = TC_IN(TC_INSTANTIATED) | TC_IN(TC_INITIALIZATION) | TC_IN(TC_STEPPING);
static const unsigned GET_PHASES = TC_IN(TC_INITIALIZATION) | TC_IN(TC_STEPPING) | TC_IN(TC_TERMINATED);

/* The FMI 2 logger takes a printf format: escape '%' so that the text arrives as written. */
static void logger2(const tc_instance *inst, int status, const char *category, const char *message) {
    char escaped[2 * sizeof inst->message + 1];
    size_t k = 0;
    fmi2CallbackLogger host = (fmi2CallbackLogger)inst->host_logger;
    for (; *message != '\0' && k + 2 < sizeof escaped; message++) {
        if (*message == '%') escaped[k++] = '%';
        escaped[k++] = *message;
    }
    escaped[k] = '\0';
    host((fmi2ComponentEnvironment)inst->host_env, inst->name, (fmi2Status)status, category, escaped);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    REQUIRE("fmi2SetDebugLogging", TC_ANY_PHASE);
    return (fmi2Status)tc_set_debug_logging(INST, loggingOn != fmi2False, nCategories, categories, CATEGORIES,
                                            "fmi2SetDebugLogging");
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    tc_logger logger = NULL;
    tc_function host = NULL;
    void *env = NULL;
    tc_alloc_fn alloc = NULL;
    tc_free_fn dealloc = NULL;
    tc_instance *inst;
    (void)fmuResourceLocation; /* the model is compiled in */
    (void)visible;
    if (functions != NULL && functions->logger != NULL) {
        logger = logger2;
        host = (tc_function)functions->logger;
        env = functions->componentEnvironment;
    }
    if (functions != NULL && functions->allocateMemory != NULL && functions->freeMemory != NULL) {
        alloc = functions->allocateMemory;
        dealloc = functions->freeMemory;
    }
    if (fmuType != fmi2CoSimulation) {
        if (logger != NULL)
            ((fmi2CallbackLogger)host)(env, instanceName ? instanceName : "", fmi2Error, "logStatusError",
                                       "fmi2Instantiate: this FMU supports co-simulation only; not instantiated");
        return NULL;
    }
    inst = tc_instantiate(&tc_model_data, instanceName, fmuGUID, logger, host, env, loggingOn != fmi2False, 1, alloc,
                          dealloc, "fmi2Instantiate");
    return (fmi2Component)inst;
}

void fmi2FreeInstance(fmi2Component c) {
    if (tc_valid(c)) tc_free_instance(INST);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined;
    (void)tolerance;
    REQUIRE("fmi2SetupExperiment", TC_IN(TC_INSTANTIATED));
    if (!isfinite(startTime) || (stopTimeDefined && !(stopTime >= startTime))) {
        tc_log(INST, TC_ERROR, "fmi2SetupExperiment: start time %g s, stop time %g s: need a finite start time "
               "and stop time >= start time; call refused", startTime, stopTime);
        return fmi2Error;
    }
    INST->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    REQUIRE("fmi2EnterInitializationMode", TC_IN(TC_INSTANTIATED));
    return (fmi2Status)tc_enter_initialization(INST, INST->time, "fmi2EnterInitializationMode");
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    REQUIRE("fmi2ExitInitializationMode", TC_IN(TC_INITIALIZATION));
    return (fmi2Status)tc_exit_initialization(INST, "fmi2ExitInitializationMode");
}

fmi2Status fmi2Terminate(fmi2Component c) {
    REQUIRE("fmi2Terminate", TC_IN(TC_STEPPING));
    return (fmi2Status)tc_terminate(INST, "fmi2Terminate");
}

fmi2Status fmi2Reset(fmi2Component c) {
    REQUIRE("fmi2Reset", TC_ANY_PHASE);
    return (fmi2Status)tc_reset(INST, "fmi2Reset");
}

/* ------------------------------------------------------------------ values */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    size_t k;
    REQUIRE("fmi2GetReal", GET_PHASES);
    if (tc_check_references(INST, vr, nvr, value, TC_REAL, "fmi2GetReal") != TC_OK) return fmi2Error;
    for (k = 0; k < nvr; k++) tc_get_value(INST, vr[k], TC_REAL, &value[k], NULL, NULL, "fmi2GetReal");
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    size_t k;
    REQUIRE("fmi2GetInteger", GET_PHASES);
    if (tc_check_references(INST, vr, nvr, value, TC_INTEGER, "fmi2GetInteger") != TC_OK) return fmi2Error;
    for (k = 0; k < nvr; k++) {
        long i = 0;
        tc_get_value(INST, vr[k], TC_INTEGER, NULL, &i, NULL, "fmi2GetInteger");
        value[k] = (fmi2Integer)i;
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    size_t k;
    REQUIRE("fmi2GetBoolean", GET_PHASES);
    if (tc_check_references(INST, vr, nvr, value, TC_BOOLEAN, "fmi2GetBoolean") != TC_OK) return fmi2Error;
    for (k = 0; k < nvr; k++) {
        long i = 0;
        tc_get_value(INST, vr[k], TC_BOOLEAN, NULL, &i, NULL, "fmi2GetBoolean");
        value[k] = i ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    size_t k;
    REQUIRE("fmi2GetString", GET_PHASES);
    if (tc_check_references(INST, vr, nvr, value, TC_STRING, "fmi2GetString") != TC_OK) return fmi2Error;
    for (k = 0; k < nvr; k++) tc_get_value(INST, vr[k], TC_STRING, NULL, NULL, &value[k], "fmi2GetString");
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    size_t k;
    REQUIRE("fmi2SetReal", SET_PHASES);
    if (tc_check_references(INST, vr, nvr, value, TC_REAL, "fmi2SetReal") != TC_OK) return fmi2Error;
    for (k = 0; k < nvr; k++)
        if (tc_set_value(INST, vr[k], TC_REAL, value[k], 0, NULL, 0, "fmi2SetReal") != TC_OK) return fmi2Error;
    for (k = 0; k < nvr; k++) tc_set_value(INST, vr[k], TC_REAL, value[k], 0, NULL, 1, "fmi2SetReal");
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    size_t k;
    REQUIRE("fmi2SetInteger", SET_PHASES);
    if (tc_check_references(INST, vr, nvr, value, TC_INTEGER, "fmi2SetInteger") != TC_OK) return fmi2Error;
    for (k = 0; k < nvr; k++)
        if (tc_set_value(INST, vr[k], TC_INTEGER, 0.0, value[k], NULL, 0, "fmi2SetInteger") != TC_OK)
            return fmi2Error;
    return fmi2OK; /* integers are fixed parameters: nothing to apply */
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    size_t k;
    REQUIRE("fmi2SetBoolean", SET_PHASES);
    if (tc_check_references(INST, vr, nvr, value, TC_BOOLEAN, "fmi2SetBoolean") != TC_OK) return fmi2Error;
    for (k = 0; k < nvr; k++)
        if (tc_set_value(INST, vr[k], TC_BOOLEAN, 0.0, value[k] != fmi2False, NULL, 0, "fmi2SetBoolean") != TC_OK)
            return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    size_t k;
    REQUIRE("fmi2SetString", SET_PHASES);
    if (tc_check_references(INST, vr, nvr, value, TC_STRING, "fmi2SetString") != TC_OK) return fmi2Error;
    for (k = 0; k < nvr; k++)
        if (tc_set_value(INST, vr[k], TC_STRING, 0.0, 0, value[k], 0, "fmi2SetString") != TC_OK) return fmi2Error;
    return fmi2OK;
}

/* ------------------------------------------------------------------ FMU state */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    REQUIRE("fmi2GetFMUstate", TC_ANY_PHASE);
    return (fmi2Status)tc_get_state(INST, FMUstate, "fmi2GetFMUstate");
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    REQUIRE("fmi2SetFMUstate", TC_ANY_PHASE);
    return (fmi2Status)tc_set_state(INST, FMUstate, "fmi2SetFMUstate");
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    REQUIRE("fmi2FreeFMUstate", TC_ANY_PHASE);
    return (fmi2Status)tc_free_state(INST, FMUstate, "fmi2FreeFMUstate");
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    REQUIRE("fmi2SerializedFMUstateSize", TC_ANY_PHASE);
    return (fmi2Status)tc_serialized_state_size(INST, FMUstate, size, "fmi2SerializedFMUstateSize");
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    REQUIRE("fmi2SerializeFMUstate", TC_ANY_PHASE);
    return (fmi2Status)tc_serialize_state(INST, FMUstate, (unsigned char *)serializedState, size,
                                          "fmi2SerializeFMUstate");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    REQUIRE("fmi2DeSerializeFMUstate", TC_ANY_PHASE);
    return (fmi2Status)tc_deserialize_state(INST, (const unsigned char *)serializedState, size, FMUstate,
                                            "fmi2DeSerializeFMUstate");
}

/* ------------------------------------------------------------------ co-simulation */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentCommunicationPoint) {
    (void)noSetFMUStatePriorToCurrentCommunicationPoint;
    if (!tc_valid(c)) return fmi2Error;
    return (fmi2Status)tc_do_step(INST, currentCommunicationPoint, communicationStepSize, "fmi2DoStep");
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    return (fmi2Status)tc_unsupported(c, "fmi2CancelStep", "no asynchronous step is ever pending (fmi2DoStep "
                                      "never returns fmi2Pending); call refused");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return (fmi2Status)tc_unsupported(c, "fmi2SetRealInputDerivatives", "inputs are held over a step "
                                      "(canInterpolateInputs=false); call refused");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return (fmi2Status)tc_unsupported(c, "fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder=0; call refused");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return (fmi2Status)tc_unsupported(c, "fmi2GetDirectionalDerivative",
                                      "providesDirectionalDerivative=false; call refused");
}

static fmi2Status status_query(fmi2Component c, const char *function, int kind, int supported) {
    if (!tc_valid(c)) return fmi2Error;
    if (!supported) {
        tc_log(INST, TC_DISCARD, "%s: status kind %d is not available (fmi2DoStep is synchronous)", function, kind);
        return fmi2Discard;
    }
    return fmi2OK;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    fmi2Status st = status_query(c, "fmi2GetStatus", (int)s, 0);
    (void)value;
    return st;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    fmi2Status st = status_query(c, "fmi2GetRealStatus", (int)s, s == fmi2LastSuccessfulTime && value != NULL);
    if (st == fmi2OK) *value = INST->time;
    return st;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)value;
    return status_query(c, "fmi2GetIntegerStatus", (int)s, 0);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    fmi2Status st = status_query(c, "fmi2GetBooleanStatus", (int)s, s == fmi2Terminated && value != NULL);
    if (st == fmi2OK) *value = fmi2False; /* the FMU never asks to end the simulation */
    return st;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)value;
    return status_query(c, "fmi2GetStringStatus", (int)s, 0);
}

/* ------------------------------------------------------------------ model exchange: not provided */

#define NOT_ME "this FMU implements co-simulation only; call refused"

fmi2Status fmi2EnterEventMode(fmi2Component c) { return (fmi2Status)tc_unsupported(c, "fmi2EnterEventMode", NOT_ME); }

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *fmi2eventInfo) {
    (void)fmi2eventInfo;
    return (fmi2Status)tc_unsupported(c, "fmi2NewDiscreteStates", NOT_ME);
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    return (fmi2Status)tc_unsupported(c, "fmi2EnterContinuousTimeMode", NOT_ME);
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    return (fmi2Status)tc_unsupported(c, "fmi2CompletedIntegratorStep", NOT_ME);
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    (void)time;
    return (fmi2Status)tc_unsupported(c, "fmi2SetTime", NOT_ME);
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    (void)x; (void)nx;
    return (fmi2Status)tc_unsupported(c, "fmi2SetContinuousStates", NOT_ME);
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    (void)derivatives; (void)nx;
    return (fmi2Status)tc_unsupported(c, "fmi2GetDerivatives", NOT_ME);
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    (void)eventIndicators; (void)ni;
    return (fmi2Status)tc_unsupported(c, "fmi2GetEventIndicators", NOT_ME);
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    (void)x; (void)nx;
    return (fmi2Status)tc_unsupported(c, "fmi2GetContinuousStates", NOT_ME);
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    (void)x_nominal; (void)nx;
    return (fmi2Status)tc_unsupported(c, "fmi2GetNominalsOfContinuousStates", NOT_ME);
}
