/*
 * fmi3_entry.c -- the FMI 3.0 co-simulation entry layer over ONE fv_model_class.
 *
 * The model class is chosen at compile time as in fmi2_entry.c (-DFV_MODEL_CLASS=..., or the
 * fv_fmu_config.h that build.py writes into the FMU's sources). Types: fv_model's Real, Integer,
 * Boolean and String are FMI 3.0 Float64, Int32, Boolean and String; every other type has no
 * variables (its getters and setters are fmi3Error with a message). Co-simulation only, no event
 * mode, no clocks: exitInitializationMode goes straight to step mode.
 *
 * Compile against the FMI 3.0 headers (fmpy ships them in fmpy/c-code).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "fv_entry.h"

#ifndef FV_MODEL_CLASS
#include "fv_fmu_config.h"
#endif
#ifndef FV_INSTANTIATION_TOKEN
#define FV_INSTANTIATION_TOKEN (FV_MODEL_CLASS.guid)
#endif

extern const fv_model_class FV_MODEL_CLASS;

/* fv_model's Integer is a C int: FMI 3.0 Int32 must be the same type width. */
typedef char fv_int_is_32_bits[(sizeof(int) == sizeof(fmi3Int32)) ? 1 : -1];

typedef struct {
    fv_entry entry;
    char *name;
    fmi3LogMessageCallback logger;
    fmi3InstanceEnvironment environment;
    int event_mode_used;   /* the importer asked for event mode (modelDescription: hasEventMode = false) */
} Instance;

#define INSTANCE(c) ((Instance *)(c))
#define ENTRY(c) (&INSTANCE(c)->entry)
#define REQUIRE(c) do { if ((c) == NULL) return fmi3Error; } while (0)

/* The status of a call, as fv_entry_result gives it (libcosim: see fv_entry.h). */
static fmi3Status to_fmi3(fv_entry *entry, fv_status status) { return (fmi3Status)fv_entry_result(entry, status); }

static void emit(void *layer, fv_status status, const char *category, const char *message)
{
    Instance *instance = (Instance *)layer;
    if (instance->logger != NULL) instance->logger(instance->environment, (fmi3Status)status, category, message);
}

/* Scalars only: nValues must equal nValueReferences. */
static fv_status scalar_count(Instance *instance, const char *function, size_t nvr, size_t n_values)
{
    if (nvr == n_values) return FV_OK;
    fv_entry_log(&instance->entry, FV_ERROR, "%s: nValues = %lu differs from nValueReferences = %lu (every "
                 "variable is a scalar)", function, (unsigned long)n_values, (unsigned long)nvr);
    return FV_ERROR;
}

/* ------------------------------------------------------------------------------ general */
const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    REQUIRE(instance);
    return to_fmi3(ENTRY(instance), fv_entry_set_debug_logging(ENTRY(instance), loggingOn, nCategories, categories));
}

static void log_before_instance(fmi3LogMessageCallback logger, fmi3InstanceEnvironment environment,
                                const char *format, const char *detail)
{
    char message[1200];
    if (logger == NULL) return;
    (void)snprintf(message, sizeof message, format, detail);
    logger(environment, fmi3Error, "logStatusError", message);
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    log_before_instance(logMessage, instanceEnvironment, "fmi3InstantiateModelExchange: %s is a co-simulation "
                        "FMU only", FV_MODEL_CLASS.model_identifier);
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    log_before_instance(logMessage, instanceEnvironment, "fmi3InstantiateScheduledExecution: %s is a "
                        "co-simulation FMU only", FV_MODEL_CLASS.model_identifier);
    return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    const fv_model_class *cls = &FV_MODEL_CLASS;
    const char *token = FV_INSTANTIATION_TOKEN;
    Instance *instance;
    char path[4096], why[512];
    const char *resource_dir = NULL;
    size_t length;
    (void)visible, (void)earlyReturnAllowed, (void)intermediateUpdate;
    (void)requiredIntermediateVariables;
    if (instanceName == NULL || instanceName[0] == '\0') {
        log_before_instance(logMessage, instanceEnvironment, "fmi3InstantiateCoSimulation: the instance name is %s",
                            instanceName == NULL ? "NULL" : "empty");
        return NULL;
    }
    if (instantiationToken == NULL || strcmp(instantiationToken, token) != 0) {
        log_before_instance(logMessage, instanceEnvironment, "fmi3InstantiateCoSimulation: the instantiation token "
                            "%s is not the one of this binary (the modelDescription.xml and the binary are of "
                            "different builds)", instantiationToken == NULL ? "(NULL)" : instantiationToken);
        return NULL;
    }
    if (nRequiredIntermediateVariables > 0) {
        log_before_instance(logMessage, instanceEnvironment, "fmi3InstantiateCoSimulation: %s provides no "
                            "intermediate variables", cls->model_identifier);
        return NULL;
    }
    instance = (Instance *)calloc(1, sizeof *instance);
    if (instance == NULL) return NULL;
    length = strlen(instanceName);
    instance->name = (char *)malloc(length + 1);
    if (instance->name == NULL) {
        free(instance);
        return NULL;
    }
    memcpy(instance->name, instanceName, length + 1);
    instance->logger = logMessage;
    instance->environment = instanceEnvironment;
    instance->event_mode_used = eventModeUsed ? 1 : 0;
    if (resourcePath != NULL) {
        if (fv_entry_resource_path(resourcePath, path, sizeof path, why, sizeof why) == 0) resource_dir = path;
        else if (logMessage != NULL) logMessage(instanceEnvironment, fmi3Warning, "logStatusWarning", why);
    }
    if (fv_entry_instantiate(&instance->entry, cls, token, resource_dir, loggingOn, emit, instance, calloc,
                             free) != FV_OK) {
        free(instance->name);
        free(instance);
        return NULL;
    }
    return instance;
}

void fmi3FreeInstance(fmi3Instance instance)
{
    if (instance == NULL) return;
    fv_entry_free_instance(ENTRY(instance));
    free(INSTANCE(instance)->name);
    free(instance);
}

/* ------------------------------------------------------------------------------ state machine */
fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    const char *function = "fmi3EnterInitializationMode";
    REQUIRE(instance);
    (void)toleranceDefined, (void)tolerance;
    if (fv_entry_setup(ENTRY(instance), function, startTime, stopTimeDefined, stopTime) != FV_OK) return fmi3Error;
    return to_fmi3(ENTRY(instance), fv_entry_enter_initialization(ENTRY(instance), function));
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    REQUIRE(instance);
    return to_fmi3(ENTRY(instance), fv_entry_exit_initialization(ENTRY(instance), "fmi3ExitInitializationMode"));
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    REQUIRE(instance);
    fv_entry_log(ENTRY(instance), FV_ERROR, "fmi3EnterEventMode: %s has no events (hasEventMode = false)",
                 FV_MODEL_CLASS.model_identifier);
    return fmi3Error;
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    REQUIRE(instance);
    return to_fmi3(ENTRY(instance), fv_entry_terminate(ENTRY(instance), "fmi3Terminate"));
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    REQUIRE(instance);
    return to_fmi3(ENTRY(instance), fv_entry_reset(ENTRY(instance), "fmi3Reset"));
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
    REQUIRE(instance);
    /* an importer that (against hasEventMode = false) set eventModeUsed calls this after
       exitInitializationMode: the instance is in step mode already, there are no events */
    if (INSTANCE(instance)->event_mode_used && ENTRY(instance)->phase == FV_PHASE_STEP) return fmi3OK;
    fv_entry_log(ENTRY(instance), FV_ERROR, "fmi3EnterStepMode: only from event mode, which %s does not have "
                 "(exitInitializationMode enters step mode)", FV_MODEL_CLASS.model_identifier);
    return fmi3Error;
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    fv_status status;
    REQUIRE(instance);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (eventHandlingNeeded == NULL || terminateSimulation == NULL || earlyReturn == NULL || lastSuccessfulTime == NULL) {
        fv_entry_log(ENTRY(instance), FV_ERROR, "fmi3DoStep: an output argument (eventHandlingNeeded, "
                     "terminateSimulation, earlyReturn, lastSuccessfulTime) is NULL");
        return fmi3Error;
    }
    status = fv_entry_do_step(ENTRY(instance), "fmi3DoStep", currentCommunicationPoint, communicationStepSize);
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = ENTRY(instance)->time;
    return to_fmi3(ENTRY(instance), status);
}

/* ------------------------------------------------------------------------------ variables */
#ifdef FV_TIME_VR
/* FMI 3.0's independent variable `time` (value reference FV_TIME_VR), served by the layer. */
static int names_time(const fmi3ValueReference valueReferences[], size_t nValueReferences)
{
    size_t i;
    /* a count beyond the variables (time included) is refused by fv_entry before any reading */
    if (valueReferences == NULL || nValueReferences > FV_MODEL_CLASS.n_variables + 1) return 0;
    for (i = 0; i < nValueReferences; i++)
        if (valueReferences[i] == FV_TIME_VR) return 1;
    return 0;
}
#endif

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          fmi3Float64 values[], size_t nValues)
{
    REQUIRE(instance);
    if (scalar_count(INSTANCE(instance), "fmi3GetFloat64", nValueReferences, nValues) != FV_OK) return fmi3Error;
#ifdef FV_TIME_VR
    if (names_time(valueReferences, nValueReferences)) {
        fv_status status = fv_entry_allowed(ENTRY(instance), "fmi3GetFloat64", FV_ANY_PHASE);
        size_t i;
        if (values == NULL || nValueReferences > FV_MODEL_CLASS.n_variables + 1) {
            fv_entry_log(ENTRY(instance), FV_ERROR, "fmi3GetFloat64: values is NULL or nValueReferences too large");
            return fmi3Error;
        }
        for (i = 0; status <= FV_WARNING && i < nValueReferences; i++) {
            fv_status s = FV_OK;
            if (valueReferences[i] == FV_TIME_VR) values[i] = ENTRY(instance)->time;
            else s = fv_entry_get_real(ENTRY(instance), "fmi3GetFloat64", &valueReferences[i], 1, &values[i]);
            if (s > status) status = s;
        }
        return to_fmi3(ENTRY(instance), status);
    }
#endif
    return to_fmi3(ENTRY(instance), fv_entry_get_real(ENTRY(instance), "fmi3GetFloat64", valueReferences, nValueReferences, values));
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          const fmi3Float64 values[], size_t nValues)
{
    REQUIRE(instance);
    if (scalar_count(INSTANCE(instance), "fmi3SetFloat64", nValueReferences, nValues) != FV_OK) return fmi3Error;
#ifdef FV_TIME_VR
    if (names_time(valueReferences, nValueReferences)) {
        fv_entry_log(ENTRY(instance), FV_ERROR, "fmi3SetFloat64: time (value reference %u) is the independent "
                     "variable and cannot be set", (unsigned)FV_TIME_VR);
        return fmi3Error;
    }
#endif
    return to_fmi3(ENTRY(instance), fv_entry_set_real(ENTRY(instance), "fmi3SetFloat64", valueReferences, nValueReferences, values));
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Int32 values[], size_t nValues)
{
    REQUIRE(instance);
    if (scalar_count(INSTANCE(instance), "fmi3GetInt32", nValueReferences, nValues) != FV_OK) return fmi3Error;
    return to_fmi3(ENTRY(instance), fv_entry_get_integer(ENTRY(instance), "fmi3GetInt32", valueReferences, nValueReferences,
                                        (int *)values));
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Int32 values[], size_t nValues)
{
    REQUIRE(instance);
    if (scalar_count(INSTANCE(instance), "fmi3SetInt32", nValueReferences, nValues) != FV_OK) return fmi3Error;
    return to_fmi3(ENTRY(instance), fv_entry_set_integer(ENTRY(instance), "fmi3SetInt32", valueReferences, nValueReferences,
                                        (const int *)values));
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          fmi3Boolean values[], size_t nValues)
{
    REQUIRE(instance);
    if (scalar_count(INSTANCE(instance), "fmi3GetBoolean", nValueReferences, nValues) != FV_OK) return fmi3Error;
    return to_fmi3(ENTRY(instance), fv_entry_get_boolean(ENTRY(instance), "fmi3GetBoolean", valueReferences,
                                                         nValueReferences, values, sizeof(fmi3Boolean)));
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          const fmi3Boolean values[], size_t nValues)
{
    REQUIRE(instance);
    if (scalar_count(INSTANCE(instance), "fmi3SetBoolean", nValueReferences, nValues) != FV_OK) return fmi3Error;
    return to_fmi3(ENTRY(instance), fv_entry_set_boolean(ENTRY(instance), "fmi3SetBoolean", valueReferences,
                                                         nValueReferences, values, sizeof(fmi3Boolean)));
}

fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         fmi3String values[], size_t nValues)
{
    REQUIRE(instance);
    if (scalar_count(INSTANCE(instance), "fmi3GetString", nValueReferences, nValues) != FV_OK) return fmi3Error;
    return to_fmi3(ENTRY(instance), fv_entry_get_string(ENTRY(instance), "fmi3GetString", valueReferences, nValueReferences, values));
}

fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const fmi3String values[], size_t nValues)
{
    REQUIRE(instance);
    if (scalar_count(INSTANCE(instance), "fmi3SetString", nValueReferences, nValues) != FV_OK) return fmi3Error;
    return to_fmi3(ENTRY(instance), fv_entry_set_string(ENTRY(instance), "fmi3SetString", valueReferences, nValueReferences, values));
}

/* Types without variables: every call names the type and the first reference. */
#define NO_VARIABLES_GET(NAME, T)                                                                                  \
    fmi3Status fmi3Get##NAME(fmi3Instance instance, const fmi3ValueReference valueReferences[],                    \
                             size_t nValueReferences, T values[], size_t nValues)                                  \
    {                                                                                                              \
        REQUIRE(instance);                                                                                         \
        (void)values, (void)nValues;                                                                               \
        return to_fmi3(ENTRY(instance), fv_entry_no_such_type(ENTRY(instance), "fmi3Get" #NAME, valueReferences, nValueReferences,  \
                                             #NAME));                                                              \
    }
#define NO_VARIABLES_SET(NAME, T)                                                                                  \
    fmi3Status fmi3Set##NAME(fmi3Instance instance, const fmi3ValueReference valueReferences[],                    \
                             size_t nValueReferences, const T values[], size_t nValues)                            \
    {                                                                                                              \
        REQUIRE(instance);                                                                                         \
        (void)values, (void)nValues;                                                                               \
        return to_fmi3(ENTRY(instance), fv_entry_no_such_type(ENTRY(instance), "fmi3Set" #NAME, valueReferences, nValueReferences,  \
                                             #NAME));                                                              \
    }
#define NO_VARIABLES(NAME, T) NO_VARIABLES_GET(NAME, T) NO_VARIABLES_SET(NAME, T)

NO_VARIABLES(Float32, fmi3Float32)
NO_VARIABLES(Int8, fmi3Int8)
NO_VARIABLES(UInt8, fmi3UInt8)
NO_VARIABLES(Int16, fmi3Int16)
NO_VARIABLES(UInt16, fmi3UInt16)
NO_VARIABLES(UInt32, fmi3UInt32)
NO_VARIABLES(Int64, fmi3Int64)
NO_VARIABLES(UInt64, fmi3UInt64)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    REQUIRE(instance);
    (void)valueSizes, (void)values, (void)nValues;
    return to_fmi3(ENTRY(instance), fv_entry_no_such_type(ENTRY(instance), "fmi3GetBinary", valueReferences, nValueReferences, "Binary"));
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
{
    REQUIRE(instance);
    (void)valueSizes, (void)values, (void)nValues;
    return to_fmi3(ENTRY(instance), fv_entry_no_such_type(ENTRY(instance), "fmi3SetBinary", valueReferences, nValueReferences, "Binary"));
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Clock values[])
{
    REQUIRE(instance);
    (void)values;
    return to_fmi3(ENTRY(instance), fv_entry_no_such_type(ENTRY(instance), "fmi3GetClock", valueReferences, nValueReferences, "Clock"));
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Clock values[])
{
    REQUIRE(instance);
    (void)values;
    return to_fmi3(ENTRY(instance), fv_entry_no_such_type(ENTRY(instance), "fmi3SetClock", valueReferences, nValueReferences, "Clock"));
}

/* ------------------------------------------------------------------------------ FMU state */
fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    REQUIRE(instance);
    return to_fmi3(ENTRY(instance), fv_entry_get_state(ENTRY(instance), "fmi3GetFMUState", FMUState));
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    REQUIRE(instance);
    return to_fmi3(ENTRY(instance), fv_entry_set_state(ENTRY(instance), "fmi3SetFMUState", FMUState));
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    REQUIRE(instance);
    return to_fmi3(ENTRY(instance), fv_entry_free_state(ENTRY(instance), "fmi3FreeFMUState", FMUState));
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    REQUIRE(instance);
    return to_fmi3(ENTRY(instance), fv_entry_serialized_size(ENTRY(instance), "fmi3SerializedFMUStateSize", FMUState, size));
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size)
{
    REQUIRE(instance);
    return to_fmi3(ENTRY(instance), fv_entry_serialize(ENTRY(instance), "fmi3SerializeFMUState", FMUState, (char *)serializedState,
                                      size));
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState)
{
    REQUIRE(instance);
    return to_fmi3(ENTRY(instance), fv_entry_deserialize(ENTRY(instance), "fmi3DeserializeFMUState", (const char *)serializedState,
                                        size, FMUState));
}

/* ------------------------------------------------------------------------------ not provided */
static fmi3Status not_provided(fmi3Instance instance, const char *function, const char *why)
{
    REQUIRE(instance);
    fv_entry_log(ENTRY(instance), FV_ERROR, "%s: not provided by %s (%s)", function, FV_MODEL_CLASS.model_identifier,
                 why);
    return fmi3Error;
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    (void)valueReference, (void)nDependencies;
    return not_provided(instance, "fmi3GetNumberOfVariableDependencies", "see ModelStructure");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies)
{
    (void)dependent, (void)elementIndicesOfDependent, (void)independents, (void)elementIndicesOfIndependents;
    (void)dependencyKinds, (void)nDependencies;
    return not_provided(instance, "fmi3GetVariableDependencies", "see ModelStructure");
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed, (void)sensitivity;
    (void)nSensitivity;
    return not_provided(instance, "fmi3GetDirectionalDerivative", "providesDirectionalDerivatives = false");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed, (void)sensitivity;
    (void)nSensitivity;
    return not_provided(instance, "fmi3GetAdjointDerivative", "providesAdjointDerivatives = false");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance)
{
    return not_provided(instance, "fmi3EnterConfigurationMode", "no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance)
{
    return not_provided(instance, "fmi3ExitConfigurationMode", "no structural parameters");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
{
    (void)valueReferences, (void)nValueReferences, (void)intervals, (void)qualifiers;
    return not_provided(instance, "fmi3GetIntervalDecimal", "no clocks");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[])
{
    (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions, (void)qualifiers;
    return not_provided(instance, "fmi3GetIntervalFraction", "no clocks");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[])
{
    (void)valueReferences, (void)nValueReferences, (void)shifts;
    return not_provided(instance, "fmi3GetShiftDecimal", "no clocks");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions;
    return not_provided(instance, "fmi3GetShiftFraction", "no clocks");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[])
{
    (void)valueReferences, (void)nValueReferences, (void)intervals;
    return not_provided(instance, "fmi3SetIntervalDecimal", "no clocks");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions;
    return not_provided(instance, "fmi3SetIntervalFraction", "no clocks");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[])
{
    (void)valueReferences, (void)nValueReferences, (void)shifts;
    return not_provided(instance, "fmi3SetShiftDecimal", "no clocks");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions;
    return not_provided(instance, "fmi3SetShiftFraction", "no clocks");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance)
{
    return not_provided(instance, "fmi3EvaluateDiscreteStates", "no event mode");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime)
{
    (void)discreteStatesNeedUpdate, (void)terminateSimulation, (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged, (void)nextEventTimeDefined, (void)nextEventTime;
    return not_provided(instance, "fmi3UpdateDiscreteStates", "no event mode");
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance)
{
    return not_provided(instance, "fmi3EnterContinuousTimeMode", "co-simulation only");
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint, (void)enterEventMode, (void)terminateSimulation;
    return not_provided(instance, "fmi3CompletedIntegratorStep", "co-simulation only");
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    (void)time;
    return not_provided(instance, "fmi3SetTime", "co-simulation only");
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    (void)continuousStates, (void)nContinuousStates;
    return not_provided(instance, "fmi3SetContinuousStates", "co-simulation only");
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates)
{
    (void)derivatives, (void)nContinuousStates;
    return not_provided(instance, "fmi3GetContinuousStateDerivatives", "co-simulation only");
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators)
{
    (void)eventIndicators, (void)nEventIndicators;
    return not_provided(instance, "fmi3GetEventIndicators", "co-simulation only");
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    (void)continuousStates, (void)nContinuousStates;
    return not_provided(instance, "fmi3GetContinuousStates", "co-simulation only");
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates)
{
    (void)nominals, (void)nContinuousStates;
    return not_provided(instance, "fmi3GetNominalsOfContinuousStates", "co-simulation only");
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
{
    (void)nEventIndicators;
    return not_provided(instance, "fmi3GetNumberOfEventIndicators", "co-simulation only");
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
{
    (void)nContinuousStates;
    return not_provided(instance, "fmi3GetNumberOfContinuousStates", "co-simulation only");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues)
{
    (void)valueReferences, (void)nValueReferences, (void)orders, (void)values, (void)nValues;
    return not_provided(instance, "fmi3GetOutputDerivatives", "maxOutputDerivativeOrder = 0");
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{
    (void)clockReference, (void)activationTime;
    return not_provided(instance, "fmi3ActivateModelPartition", "co-simulation only");
}
