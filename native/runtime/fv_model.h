/*
 * fv_model.h -- the one interface between a flexvehicle model written in C and the thin FMI
 * entry layers (native/fmi2/, native/fmi3/) and the in-process binding
 * (src/flexvehicle/runtime.py).
 *
 * Pattern (after the Modelica Association's Reference-FMUs, written anew here): one model code,
 * two thin entry layers. A model is described by one constant `fv_model_class` (a table of its
 * variables and a few functions). The entry layers own everything FMI: the state machine, the
 * instantiation token (GUID) check, the status mapping, FMU-state objects (get/set/free/serialize),
 * the check that a variable reference exists and has the right type and causality for the call.
 * The model owns the physics and the parameter checks, and reports problems through fv_log.
 *
 * Rules for models:
 *  - plain C99, libc and libm only; no global mutable state (everything in the instance);
 *  - every mutable value of an instance (parameters, inputs, state, time, held values, flags) lives
 *    in ONE plain-old-data block of `state_size` bytes at `cls->state(instance)`; immutable data
 *    (exported matrices, a thrust table read at initialization) may be pointed to from elsewhere in
 *    the instance, and must be derivable again from the POD block (the entry layer restores an FMU
 *    state by memcpy of that block, then calls `cls->state_restored` so the model can re-derive
 *    caches; the model returns an error status if the restored block cannot be used);
 *  - setters are called only with references of the right type (checked by the layer against the
 *    variable table); the model still checks values (NaN, range) and returns FV_ERROR (invalid
 *    parameter), FV_DISCARD (impossible input: NaN, infinite, density <= 0 ...) with a message that
 *    names the variable and the value;
 *  - string values passed to set_string may be any bytes up to FV_MAX_STRING-1; the model copies
 *    them into its POD block (fixed-size char array) and never keeps the caller's pointer.
 *
 * What the entry layers (native/fmi_common/fv_entry.c) guarantee a model:
 *  - every call comes in a state FMI allows it in, with existing value references of the setter's
 *    type and a causality that may be set now (fixed parameters before exitInitializationMode);
 *  - do_step gets the host's currentCommunicationPoint, which the layer has checked equals the
 *    FMU's time (to 1e-9 relative + 1e-6 of the step), and a finite step > 0 within stopTime;
 *  - a do_step that returns FV_DISCARD may leave its POD block changed: the layer copies the block
 *    back to what it was before the step and calls state_restored, so the instance is at the
 *    communication point bit for bit (the host may change an input and retry);
 *  - FV_ERROR or FV_FATAL from exit_initialization or do_step puts the instance in the error state
 *    (only get, reset, free and FMU-state calls afterwards), with the model's last error message
 *    repeated to a host that calls anything else;
 *  - the instantiation token the host must give is the build's (build_standalone.py writes it
 *    into fv_fmu_config.h); `guid` is used only when the layer is compiled without one (tests).
 */
#ifndef FV_MODEL_H
#define FV_MODEL_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Status, ordered like fmi2Status / fmi3Status (OK, Warning, Discard, Error, Fatal). */
typedef enum {
    FV_OK = 0,
    FV_WARNING = 1,
    FV_DISCARD = 2,
    FV_ERROR = 3,
    FV_FATAL = 4
} fv_status;

typedef enum { FV_REAL = 0, FV_INTEGER = 1, FV_BOOLEAN = 2, FV_STRING = 3 } fv_type;

typedef enum {
    FV_PARAMETER = 0,          /* fixed: settable before exitInitializationMode only      */
    FV_TUNABLE_PARAMETER = 1,  /* settable before init and between steps                  */
    FV_INPUT = 2,              /* settable at any time after instantiation                */
    FV_OUTPUT = 3,             /* get only                                                */
    FV_CALCULATED_PARAMETER = 4,
    FV_LOCAL = 5
} fv_causality;

/* Longest string value a model stores, terminating NUL included. */
#define FV_MAX_STRING 4096

/* Log categories (modelDescription LogCategories): every message carries one. */
#define FV_LOG_ERROR "logStatusError"
#define FV_LOG_DISCARD "logStatusDiscard"
#define FV_LOG_WARNING "logStatusWarning"
#define FV_LOG_INFO "logEvents"

/* The logger an entry layer gives the model: env is the layer's own pointer. */
typedef void (*fv_logger)(void *env, fv_status status, const char *category, const char *message);

typedef struct {
    fv_logger log;
    void *env;
} fv_log_sink;

/* printf-style helper (fv_log.c): formats into a bounded buffer and calls sink->log. */
void fv_log(const fv_log_sink *sink, fv_status status, const char *category, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;

/* vsnprintf into out[size] (nothing when out is NULL or size is 0): the one bounded formatter
   of the models' messages (fv_log.c). */
void fv_format(char *out, size_t size, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

typedef struct {
    unsigned int vr;           /* value reference, equal to the Python FMU's */
    const char *name;          /* exact SPEC name */
    fv_type type;
    fv_causality causality;
} fv_variable;

typedef struct fv_model_class {
    const char *model_identifier;  /* "FlexibleVehicle", "ThrustAtmosphere", "Autopilot" */
    const char *guid;              /* instantiation token; the layer compares it */
    const fv_variable *variables;
    size_t n_variables;
    size_t state_size;             /* bytes of the POD block */

    /* resource_dir: absolute file-system path of the FMU's resources folder (no URI), may be NULL. */
    void *(*instantiate)(const char *resource_dir, const fv_log_sink *sink);
    void (*free_instance)(void *instance);
    /* back to the state right after instantiate (parameters to their start values) */
    fv_status (*reset)(void *instance);

    fv_status (*set_real)(void *instance, unsigned int vr, double value);
    fv_status (*get_real)(void *instance, unsigned int vr, double *value);
    fv_status (*set_integer)(void *instance, unsigned int vr, int value);
    fv_status (*get_integer)(void *instance, unsigned int vr, int *value);
    fv_status (*set_boolean)(void *instance, unsigned int vr, int value);
    fv_status (*get_boolean)(void *instance, unsigned int vr, int *value);
    fv_status (*set_string)(void *instance, unsigned int vr, const char *value);
    fv_status (*get_string)(void *instance, unsigned int vr, const char **value);

    /* enterInitializationMode (start_time from setupExperiment / fmi3 startTime). */
    fv_status (*enter_initialization)(void *instance, double start_time);
    /* exitInitializationMode: validates every parameter (FV_ERROR naming the first bad one),
       reads files, computes the initial state. */
    fv_status (*exit_initialization)(void *instance);
    /* advance from current_time by step_size (the layer has checked the times are consistent) */
    fv_status (*do_step)(void *instance, double current_time, double step_size);

    void *(*state)(void *instance);                /* the POD block */
    fv_status (*state_restored)(void *instance);   /* after the layer wrote a saved block */
} fv_model_class;

#ifdef __cplusplus
}
#endif

#endif /* FV_MODEL_H */
