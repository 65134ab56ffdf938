/*
 * fmi2_entry.c -- the FMI 2.0 co-simulation entry layer over ONE fv_model_class.
 *
 * The model class is chosen at compile time: -DFV_MODEL_CLASS=fv_thrust_atmosphere_class (and
 * optionally -DFV_INSTANTIATION_TOKEN="\"{...}\""), or, when FV_MODEL_CLASS is not defined, by
 * the header fv_fmu_config.h that build.py writes into the FMU's sources (so that a tool compiles
 * the source FMU with no preprocessor definitions: FMI 2.0 SourceFiles cannot carry any).
 *
 * Everything version-independent (state machine, variable checks, time consistency, FMU states,
 * resource location, log categories) lives in fv_entry.c; this file translates FMI 2.0 types and
 * callbacks. Compile against the FMI 2.0 headers (fmpy ships them in fmpy/c-code).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fv_entry.h"

#ifndef FV_MODEL_CLASS
#include "fv_fmu_config.h"
#endif
#ifndef FV_INSTANTIATION_TOKEN
#define FV_INSTANTIATION_TOKEN (FV_MODEL_CLASS.guid)
#endif

extern const fv_model_class FV_MODEL_CLASS;

typedef struct {
    fv_entry entry;
    char *name;
    fmi2CallbackLogger logger;
    fmi2CallbackFreeMemory free_memory;
    fmi2ComponentEnvironment environment;
} Instance;

#define INSTANCE(c) ((Instance *)(c))
#define ENTRY(c) (&INSTANCE(c)->entry)
/* A NULL instance cannot log: every call on it is fmi2Error. */
#define REQUIRE(c) do { if ((c) == NULL) return fmi2Error; } while (0)

/* The status of a call, as fv_entry_result gives it (libcosim: see fv_entry.h). */
static fmi2Status to_fmi2(fv_entry *entry, fv_status status) { return (fmi2Status)fv_entry_result(entry, status); }

static void emit(void *layer, fv_status status, const char *category, const char *message)
{
    Instance *instance = (Instance *)layer;
    if (instance->logger != NULL)
        instance->logger(instance->environment, instance->name, (fmi2Status)status, category, "%s", message);
}

/* ------------------------------------------------------------------------------ general */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    REQUIRE(c);
    return to_fmi2(ENTRY(c), fv_entry_set_debug_logging(ENTRY(c), loggingOn, nCategories, categories));
}

static void log_before_instance(const fmi2CallbackFunctions *functions, fmi2String name, const char *format,
                                const char *detail)
{
    char message[1200];
    if (functions == NULL || functions->logger == NULL) return;
    (void)snprintf(message, sizeof message, format, detail);
    functions->logger(functions->componentEnvironment, name != NULL ? name : "(null)", fmi2Error, "logStatusError",
                      "%s", message);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    const fv_model_class *cls = &FV_MODEL_CLASS;
    const char *token = FV_INSTANTIATION_TOKEN;
    fmi2CallbackAllocateMemory allocate;
    fmi2CallbackFreeMemory release;
    Instance *instance;
    char path[4096], why[512];
    const char *resource_dir = NULL;
    size_t length;
    (void)visible;
    if (functions == NULL) return NULL;
    if (instanceName == NULL || instanceName[0] == '\0') {
        log_before_instance(functions, instanceName, "fmi2Instantiate: the instance name is %s",
                            instanceName == NULL ? "NULL" : "empty");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        log_before_instance(functions, instanceName, "fmi2Instantiate: %s is a co-simulation FMU only "
                            "(fmuType = fmi2ModelExchange requested)", cls->model_identifier);
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, token) != 0) {
        log_before_instance(functions, instanceName, "fmi2Instantiate: the GUID %s is not the one of this binary "
                            "(the modelDescription.xml and the binary are of different builds)",
                            fmuGUID == NULL ? "(NULL)" : fmuGUID);
        return NULL;
    }
    /* the host's allocator (FMI 2.0), or the C library's when the host gives none */
    allocate = functions->allocateMemory;
    release = functions->freeMemory;
    if (allocate == NULL || release == NULL) {
        allocate = calloc;
        release = free;
    }
    instance = (Instance *)allocate(1, sizeof *instance);
    if (instance == NULL) return NULL;
    length = strlen(instanceName);
    instance->name = (char *)allocate(length + 1, 1);
    if (instance->name == NULL) {
        release(instance);
        return NULL;
    }
    memcpy(instance->name, instanceName, length + 1);
    instance->logger = functions->logger;
    instance->free_memory = release;
    instance->environment = functions->componentEnvironment;
    if (fmuResourceLocation != NULL) {
        if (fv_entry_resource_path(fmuResourceLocation, path, sizeof path, why, sizeof why) == 0) resource_dir = path;
        else if (instance->logger != NULL)
            instance->logger(instance->environment, instance->name, fmi2Warning, "logStatusWarning",
                             "fmi2Instantiate: %s; the model gets no resources folder", why);
    }
    if (fv_entry_instantiate(&instance->entry, cls, token, resource_dir, loggingOn, emit, instance,
                             (fv_entry_alloc)allocate, (fv_entry_free)release) != FV_OK) {
        release(instance->name);
        release(instance);
        return NULL;
    }
    return instance;
}

void fmi2FreeInstance(fmi2Component c)
{
    Instance *instance = INSTANCE(c);
    fmi2CallbackFreeMemory release;
    if (instance == NULL) return;
    release = instance->free_memory;
    fv_entry_free_instance(&instance->entry);
    release(instance->name);
    release(instance);
}

/* ------------------------------------------------------------------------------ state machine */
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    REQUIRE(c);
    (void)toleranceDefined;
    (void)tolerance;
    return to_fmi2(ENTRY(c), fv_entry_setup(ENTRY(c), "fmi2SetupExperiment", startTime, stopTimeDefined, stopTime));
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    REQUIRE(c);
    return to_fmi2(ENTRY(c), fv_entry_enter_initialization(ENTRY(c), "fmi2EnterInitializationMode"));
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    REQUIRE(c);
    return to_fmi2(ENTRY(c), fv_entry_exit_initialization(ENTRY(c), "fmi2ExitInitializationMode"));
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    REQUIRE(c);
    return to_fmi2(ENTRY(c), fv_entry_terminate(ENTRY(c), "fmi2Terminate"));
}

fmi2Status fmi2Reset(fmi2Component c)
{
    REQUIRE(c);
    return to_fmi2(ENTRY(c), fv_entry_reset(ENTRY(c), "fmi2Reset"));
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    REQUIRE(c);
    (void)noSetFMUStatePriorToCurrentPoint;
    return to_fmi2(ENTRY(c), fv_entry_do_step(ENTRY(c), "fmi2DoStep", currentCommunicationPoint, communicationStepSize));
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    REQUIRE(c);
    fv_entry_log(ENTRY(c), FV_ERROR, "fmi2CancelStep: doStep never runs asynchronously here (canRunAsynchronuously = false)");
    return fmi2Error;
}

/* ------------------------------------------------------------------------------ variables */
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    REQUIRE(c);
    return to_fmi2(ENTRY(c), fv_entry_get_real(ENTRY(c), "fmi2GetReal", vr, nvr, value));
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    REQUIRE(c);
    return to_fmi2(ENTRY(c), fv_entry_set_real(ENTRY(c), "fmi2SetReal", vr, nvr, value));
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    REQUIRE(c);
    return to_fmi2(ENTRY(c), fv_entry_get_integer(ENTRY(c), "fmi2GetInteger", vr, nvr, value));
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    REQUIRE(c);
    return to_fmi2(ENTRY(c), fv_entry_set_integer(ENTRY(c), "fmi2SetInteger", vr, nvr, value));
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    REQUIRE(c);
    return to_fmi2(ENTRY(c), fv_entry_get_boolean(ENTRY(c), "fmi2GetBoolean", vr, nvr, value, sizeof(fmi2Boolean)));
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    REQUIRE(c);
    return to_fmi2(ENTRY(c), fv_entry_set_boolean(ENTRY(c), "fmi2SetBoolean", vr, nvr, value, sizeof(fmi2Boolean)));
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    REQUIRE(c);
    return to_fmi2(ENTRY(c), fv_entry_get_string(ENTRY(c), "fmi2GetString", vr, nvr, value));
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    REQUIRE(c);
    return to_fmi2(ENTRY(c), fv_entry_set_string(ENTRY(c), "fmi2SetString", vr, nvr, value));
}

/* ------------------------------------------------------------------------------ FMU state */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    REQUIRE(c);
    return to_fmi2(ENTRY(c), fv_entry_get_state(ENTRY(c), "fmi2GetFMUstate", FMUstate));
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    REQUIRE(c);
    return to_fmi2(ENTRY(c), fv_entry_set_state(ENTRY(c), "fmi2SetFMUstate", FMUstate));
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    REQUIRE(c);
    return to_fmi2(ENTRY(c), fv_entry_free_state(ENTRY(c), "fmi2FreeFMUstate", FMUstate));
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    REQUIRE(c);
    return to_fmi2(ENTRY(c), fv_entry_serialized_size(ENTRY(c), "fmi2SerializedFMUstateSize", FMUstate, size));
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    REQUIRE(c);
    return to_fmi2(ENTRY(c), fv_entry_serialize(ENTRY(c), "fmi2SerializeFMUstate", FMUstate, serializedState, size));
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    REQUIRE(c);
    return to_fmi2(ENTRY(c), fv_entry_deserialize(ENTRY(c), "fmi2DeSerializeFMUstate", serializedState, size, FMUstate));
}

/* ------------------------------------------------------------------------------ not provided */
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    REQUIRE(c);
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    fv_entry_log(ENTRY(c), FV_ERROR, "fmi2GetDirectionalDerivative: not provided (providesDirectionalDerivative = false)");
    return fmi2Error;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    REQUIRE(c);
    (void)vr, (void)nvr, (void)order, (void)value;
    fv_entry_log(ENTRY(c), FV_ERROR, "fmi2SetRealInputDerivatives: inputs are not interpolated (canInterpolateInputs = false)");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    REQUIRE(c);
    (void)vr, (void)nvr, (void)order, (void)value;
    fv_entry_log(ENTRY(c), FV_ERROR, "fmi2GetRealOutputDerivatives: no output derivatives (maxOutputDerivativeOrder = 0)");
    return fmi2Error;
}

/* ------------------------------------------------------------------------------ status */
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    REQUIRE(c);
    (void)value;
    fv_entry_log(ENTRY(c), FV_ERROR, "fmi2GetStatus(%d): doStep never returns fmi2Pending here", (int)s);
    return fmi2Error;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    REQUIRE(c);
    if (s == fmi2LastSuccessfulTime && value != NULL
        && fv_entry_allowed(ENTRY(c), "fmi2GetRealStatus", FV_IN(FV_PHASE_STEP) | FV_IN(FV_PHASE_TERMINATED)
                            | FV_IN(FV_PHASE_ERROR)) == FV_OK) {
        *value = ENTRY(c)->time;
        return fmi2OK;
    }
    if (s != fmi2LastSuccessfulTime || value == NULL)
        fv_entry_log(ENTRY(c), FV_ERROR, "fmi2GetRealStatus: only fmi2LastSuccessfulTime with a non-NULL value");
    return fmi2Error;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    REQUIRE(c);
    (void)value;
    fv_entry_log(ENTRY(c), FV_ERROR, "fmi2GetIntegerStatus(%d): no integer status", (int)s);
    return fmi2Error;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    REQUIRE(c);
    if (s == fmi2Terminated && value != NULL) {   /* the FMU never asks to end the simulation */
        *value = fmi2False;
        return fmi2OK;
    }
    fv_entry_log(ENTRY(c), FV_ERROR, "fmi2GetBooleanStatus: only fmi2Terminated with a non-NULL value");
    return fmi2Error;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    REQUIRE(c);
    (void)value;
    fv_entry_log(ENTRY(c), FV_ERROR, "fmi2GetStringStatus(%d): no string status (doStep is never pending)", (int)s);
    return fmi2Error;
}
