/*
 * fv_entry.h -- what the FMI 2.0 and FMI 3.0 entry layers (native/fmi2/fmi2_entry.c,
 * native/fmi3/fmi3_entry.c) share: one version-independent core over ONE fv_model_class.
 *
 * The core owns the FMI semantics that do not depend on the FMI version:
 *  - the state machine (fv_phase) and the check of every call against it;
 *  - the variable table: a value reference must exist, have the type of the call and a causality
 *    that allows the call in the current phase (set an output, a fixed parameter after
 *    initialization ... is an error with a message naming the variable);
 *  - doStep time consistency (the communication point must be the FMU's time) and the rollback
 *    of a refused step (Discard leaves the instance at the communication point, bit for bit);
 *  - FMU-state objects: get (reusing an existing object), set, free, serialize, deserialize,
 *    with a header (magic, model identifier, instantiation token, size) so that a foreign state
 *    is refused; the objects of an instance are kept in a list, so a pointer that is not one of
 *    them is refused without being read;
 *  - the resource-location URI of FMI 2.0 turned into a file-system path;
 *  - categorized logging (every message carries one of FV_ENTRY_CATEGORIES);
 *  - libcosim: libcosim 0.11.2 runs the calls before the first doStep in worker threads that
 *    do not catch, so an Error or Discard there aborts the whole process. When a libcosim
 *    library is loaded (or $FLEXVEHICLE_DEFER_ERRORS is 1; 0 turns it off) such a status is
 *    returned as a Warning (the message says so) and the first doStep fails with it
 *    (fv_entry_result).
 *
 * The version layers translate types and statuses and call the host's logger.
 */
#ifndef FV_ENTRY_H
#define FV_ENTRY_H

#include <stddef.h>

#include "fv_model.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef enum {
    FV_PHASE_INSTANTIATED = 0,
    FV_PHASE_INITIALIZATION = 1,
    FV_PHASE_STEP = 2,          /* step complete (also after a refused, rolled-back step) */
    FV_PHASE_TERMINATED = 3,
    FV_PHASE_ERROR = 4,         /* a doStep or exitInitializationMode failed: reset or free */
    FV_PHASE_FATAL = 5
} fv_phase;

/* Bit masks of phases, for the allowed-phase table of each call. */
#define FV_IN(phase) (1u << (phase))
#define FV_ANY_PHASE (FV_IN(FV_PHASE_INSTANTIATED) | FV_IN(FV_PHASE_INITIALIZATION) | FV_IN(FV_PHASE_STEP) \
                      | FV_IN(FV_PHASE_TERMINATED) | FV_IN(FV_PHASE_ERROR))

/* The log categories of the modelDescription (LogCategories), in this order. */
#define FV_ENTRY_N_CATEGORIES 6
extern const char *const FV_ENTRY_CATEGORIES[FV_ENTRY_N_CATEGORIES];
extern const char *const FV_ENTRY_CATEGORY_DESCRIPTIONS[FV_ENTRY_N_CATEGORIES];

/* How a version layer passes one message to its host (already filtered by category). */
typedef void (*fv_entry_emit)(void *layer, fv_status status, const char *category, const char *message);

typedef void *(*fv_entry_alloc)(size_t count, size_t size);
typedef void (*fv_entry_free)(void *pointer);

typedef struct fv_fmu_state fv_fmu_state;

typedef struct fv_entry {
    const fv_model_class *cls;
    void *model;
    fv_log_sink sink;           /* what the model logs through */
    fv_phase phase;
    double time;                /* the FMU's time (communication point) */
    double start_time;
    double stop_time;
    int stop_time_defined;
    unsigned int enabled;       /* bit i: FV_ENTRY_CATEGORIES[i] is logged */
    fv_entry_emit emit;
    void *layer;                /* the version layer's instance, for emit */
    fv_entry_alloc alloc;
    fv_entry_free release;
    size_t *by_vr;              /* variable indices sorted by value reference */
    unsigned char *rollback;    /* state_size bytes: the POD block before a doStep */
    fv_fmu_state *states;       /* FMU-state objects of this instance (list) */
    const char *token;          /* the instantiation token this binary was built with */
    char failure[512];          /* why the instance is in FV_PHASE_ERROR */
    char problem[512];          /* the last message of status Discard or worse */
    int defer_errors;           /* libcosim: Error/Discard before the first doStep -> Warning */
    int stepped;                /* doStep was called (since instantiate or reset) */
    char deferred[512];         /* the first deferred problem: the first doStep fails with it */
} fv_entry;

/* ---- life cycle */
/* Fills *entry and instantiates the model; returns FV_ERROR (after logging why) on failure.
   resource_dir may be NULL. */
fv_status fv_entry_instantiate(fv_entry *entry, const fv_model_class *cls, const char *token,
                               const char *resource_dir, int logging_on, fv_entry_emit emit,
                               void *layer, fv_entry_alloc alloc, fv_entry_free release);
void fv_entry_free_instance(fv_entry *entry);

/* The status a version layer returns for `status` (what fv_entry_* gave): itself, or for a
   libcosim host an Error or Discard before the first doStep as a Warning (logged), remembered
   for the first doStep (see the top of this file). */
fv_status fv_entry_result(fv_entry *entry, fv_status status);

/* printf-style message of the layer itself, with the category of its status. */
void fv_entry_log(fv_entry *entry, fv_status status, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;
/* logging on/off for n named categories (n == 0: all); an unknown name is FV_ERROR. */
fv_status fv_entry_set_debug_logging(fv_entry *entry, int logging_on, size_t n, const char *const categories[]);

/* FV_OK when `function` may be called in the current phase (a mask of FV_IN bits); else logs
   "<function> is not allowed in <phase>" and returns FV_ERROR. */
fv_status fv_entry_allowed(fv_entry *entry, const char *function, unsigned int phases);
const char *fv_entry_phase_name(fv_phase phase);

/* ---- calls of the state machine (function names are the FMI ones, for messages) */
fv_status fv_entry_setup(fv_entry *entry, const char *function, double start_time, int stop_defined,
                         double stop_time);
fv_status fv_entry_enter_initialization(fv_entry *entry, const char *function);
fv_status fv_entry_exit_initialization(fv_entry *entry, const char *function);
fv_status fv_entry_do_step(fv_entry *entry, const char *function, double current_time, double step_size);
fv_status fv_entry_terminate(fv_entry *entry, const char *function);
fv_status fv_entry_reset(fv_entry *entry, const char *function);

/* ---- variables */
/* Checks one call on nvr value references before any value is touched: pointers, the count,
   every reference (exists, type, causality allowed now). set: 1 for a setter. */
fv_status fv_entry_check_access(fv_entry *entry, const char *function, const unsigned int *vr, size_t nvr,
                                const void *values, fv_type type, int set);
/* The same for a call of a type the model does not have (e.g. fmi3GetFloat32). */
fv_status fv_entry_no_such_type(fv_entry *entry, const char *function, const unsigned int *vr, size_t nvr,
                                const char *type_name);

fv_status fv_entry_set_real(fv_entry *entry, const char *function, const unsigned int *vr, size_t nvr,
                            const double *values);
fv_status fv_entry_get_real(fv_entry *entry, const char *function, const unsigned int *vr, size_t nvr,
                            double *values);
fv_status fv_entry_set_integer(fv_entry *entry, const char *function, const unsigned int *vr, size_t nvr,
                               const int *values);
fv_status fv_entry_get_integer(fv_entry *entry, const char *function, const unsigned int *vr, size_t nvr,
                               int *values);
/* Booleans of either FMI version: value_size is sizeof(fmi2Boolean) (an int) or sizeof(fmi3Boolean)
   (a bool); a value is true when any of its bytes is not 0. */
fv_status fv_entry_set_boolean(fv_entry *entry, const char *function, const unsigned int *vr, size_t nvr,
                               const void *values, size_t value_size);
fv_status fv_entry_get_boolean(fv_entry *entry, const char *function, const unsigned int *vr, size_t nvr,
                               void *values, size_t value_size);
fv_status fv_entry_set_string(fv_entry *entry, const char *function, const unsigned int *vr, size_t nvr,
                              const char *const *values);
fv_status fv_entry_get_string(fv_entry *entry, const char *function, const unsigned int *vr, size_t nvr,
                              const char **values);

/* ---- FMU state */
fv_status fv_entry_get_state(fv_entry *entry, const char *function, void **state);
fv_status fv_entry_set_state(fv_entry *entry, const char *function, void *state);
fv_status fv_entry_free_state(fv_entry *entry, const char *function, void **state);
fv_status fv_entry_serialized_size(fv_entry *entry, const char *function, void *state, size_t *size);
fv_status fv_entry_serialize(fv_entry *entry, const char *function, void *state, char *bytes, size_t size);
fv_status fv_entry_deserialize(fv_entry *entry, const char *function, const char *bytes, size_t size,
                               void **state);

/* ---- resource location (FMI 2.0 fmuResourceLocation, or an FMI 3.0 resourcePath)
   file:/p, file:///p, file://localhost/p (scheme and host case-insensitive), %XX decoded; a
   string without a scheme is taken as a path. Writes a path without trailing '/' into `path`.
   Returns 0, or -1 with the reason in `why`. */
int fv_entry_resource_path(const char *location, char *path, size_t path_size, char *why, size_t why_size);

#ifdef __cplusplus
}
#endif

#endif /* FV_ENTRY_H */
