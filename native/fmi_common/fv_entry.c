/* fv_entry.c -- the version-independent core of the FMI entry layers (see fv_entry.h). */
#if defined(__linux__) && !defined(_GNU_SOURCE)
#define _GNU_SOURCE             /* dl_iterate_phdr */
#endif
#include "fv_entry.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#if defined(__linux__)
#include <link.h>
#endif

const char *const FV_ENTRY_CATEGORIES[FV_ENTRY_N_CATEGORIES] = {
    "logEvents", "logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal", "logAll"};
const char *const FV_ENTRY_CATEGORY_DESCRIPTIONS[FV_ENTRY_N_CATEGORIES] = {
    "Initialization, parameters applied, FMU-state calls",
    "Warnings (status Warning)",
    "Refused steps and impossible inputs (status Discard)",
    "Errors: invalid calls, parameters, states (status Error)",
    "Fatal errors (status Fatal)",
    "All of the above"};

enum { CAT_EVENTS = 0, CAT_WARNING = 1, CAT_DISCARD = 2, CAT_ERROR = 3, CAT_FATAL = 4, CAT_ALL = 5 };
#define ALL_CATEGORIES ((1u << FV_ENTRY_N_CATEGORIES) - 1u)
#define ERROR_CATEGORIES ((1u << CAT_ERROR) | (1u << CAT_FATAL))


/* ---------------------------------------------------------------------------- logging */
/* strncpy that always terminates (truncating is intended: a message kept for later) */
static void copy_text(char *destination, size_t size, const char *source)
{
    size_t n = 0;
    while (n + 1 < size && source[n] != '\0') {
        destination[n] = source[n];
        n++;
    }
    destination[n] = '\0';
}

static int category_of_status(fv_status status)
{
    switch (status) {
    case FV_WARNING: return CAT_WARNING;
    case FV_DISCARD: return CAT_DISCARD;
    case FV_ERROR: return CAT_ERROR;
    case FV_FATAL: return CAT_FATAL;
    default: return CAT_EVENTS;
    }
}

static int category_index(const char *category)
{
    int i;
    if (category == NULL) return -1;
    for (i = 0; i < FV_ENTRY_N_CATEGORIES; i++)
        if (strcmp(category, FV_ENTRY_CATEGORIES[i]) == 0) return i;
    return -1;
}

static void deliver(fv_entry *entry, fv_status status, int category, const char *message)
{
    if (entry->emit == NULL || category < 0 || category >= CAT_ALL) return;
    if (!(entry->enabled & (1u << category))) return;
    entry->emit(entry->layer, status, FV_ENTRY_CATEGORIES[category], message);
}

/* The sink a model logs through: its category, or the one of its status if unknown. */
static void model_log(void *env, fv_status status, const char *category, const char *message)
{
    fv_entry *entry = (fv_entry *)env;
    int index = category_index(category);
    if (index < 0 || index == CAT_ALL) index = category_of_status(status);
    if (status >= FV_ERROR && message != NULL) copy_text(entry->failure, sizeof entry->failure, message);
    if (status >= FV_DISCARD && message != NULL) copy_text(entry->problem, sizeof entry->problem, message);
    deliver(entry, status, index, message != NULL ? message : "");
}

void fv_entry_log(fv_entry *entry, fv_status status, const char *format, ...)
{
    char message[1024];
    va_list args;
    va_start(args, format);
    (void)vsnprintf(message, sizeof message, format, args);
    va_end(args);
    if (status >= FV_ERROR) copy_text(entry->failure, sizeof entry->failure, message);
    if (status >= FV_DISCARD) copy_text(entry->problem, sizeof entry->problem, message);
    deliver(entry, status, category_of_status(status), message);
}

/* ---------------------------------------------------------------------------- libcosim */
#if defined(__linux__)
static int is_libcosim(struct dl_phdr_info *info, size_t size, void *data)
{
    const char *name = info->dlpi_name, *base;
    (void)size, (void)data;
    if (name == NULL || name[0] == '\0') return 0;
    base = strrchr(name, '/');
    base = base != NULL ? base + 1 : name;
    return strncmp(base, "libcosim.so", 11) == 0 || strncmp(base, "libcosimc.so", 12) == 0;
}
#endif

/* 1 when an Error or Discard before the first doStep is deferred to it (see fv_entry.h). */
static int defer_initialization_errors(void)
{
    const char *setting = getenv("FLEXVEHICLE_DEFER_ERRORS");
    if (setting != NULL && setting[0] != '\0') return strcmp(setting, "0") != 0;
#if defined(__linux__)
    return dl_iterate_phdr(is_libcosim, NULL) != 0;
#else
    return 0;
#endif
}

fv_status fv_entry_result(fv_entry *entry, fv_status status)
{
    if (!entry->defer_errors || entry->stepped || (status != FV_ERROR && status != FV_DISCARD)) return status;
    if (entry->deferred[0] == '\0')
        copy_text(entry->deferred, sizeof entry->deferred, entry->problem[0] ? entry->problem : "an earlier call failed");
    fv_entry_log(entry, FV_WARNING, "%s [reported as a warning: libcosim aborts the whole process on an Error "
                 "before the first doStep, which fails with it]", entry->problem[0] ? entry->problem : "a call failed");
    return FV_WARNING;
}

fv_status fv_entry_set_debug_logging(fv_entry *entry, int logging_on, size_t n, const char *const categories[])
{
    size_t i;
    unsigned int mask = 0;
    if (n > 0 && categories == NULL) {
        fv_entry_log(entry, FV_ERROR, "SetDebugLogging: nCategories = %lu but categories is NULL", (unsigned long)n);
        return FV_ERROR;
    }
    for (i = 0; i < n; i++) {
        int index = category_index(categories[i]);
        if (index < 0) {
            fv_entry_log(entry, FV_ERROR, "SetDebugLogging: unknown log category %s%s%s (the categories are "
                         "logEvents, logStatusWarning, logStatusDiscard, logStatusError, logStatusFatal, logAll)",
                         categories[i] ? "\"" : "", categories[i] ? categories[i] : "NULL", categories[i] ? "\"" : "");
            return FV_ERROR;
        }
        mask |= index == CAT_ALL ? ALL_CATEGORIES : (1u << index);
    }
    if (n == 0) mask = ALL_CATEGORIES;
    if (logging_on) entry->enabled |= mask;
    else entry->enabled &= ~mask;
    return FV_OK;
}

/* ---------------------------------------------------------------------------- phases */
const char *fv_entry_phase_name(fv_phase phase)
{
    switch (phase) {
    case FV_PHASE_INSTANTIATED: return "the instantiated state (before initialization)";
    case FV_PHASE_INITIALIZATION: return "initialization mode";
    case FV_PHASE_STEP: return "step mode (initialized)";
    case FV_PHASE_TERMINATED: return "the terminated state";
    case FV_PHASE_ERROR: return "the error state";
    default: return "the fatal state";
    }
}

fv_status fv_entry_allowed(fv_entry *entry, const char *function, unsigned int phases)
{
    if (phases & FV_IN(entry->phase)) return FV_OK;
    if (entry->phase == FV_PHASE_ERROR) {  /* the failure stays the one that made the error state */
        char failure[sizeof entry->failure];
        memcpy(failure, entry->failure, sizeof failure);
        fv_entry_log(entry, FV_ERROR, "%s is not allowed in the error state (after: %s); reset or free the instance",
                     function, failure[0] ? failure : "an earlier error");
        memcpy(entry->failure, failure, sizeof failure);
    } else
        fv_entry_log(entry, FV_ERROR, "%s is not allowed in %s", function, fv_entry_phase_name(entry->phase));
    return FV_ERROR;
}

/* ---------------------------------------------------------------------------- variables */
static const fv_variable *variable_at(const fv_entry *entry, size_t k)
{
    return &entry->cls->variables[entry->by_vr[k]];
}

static const fv_variable *find_variable(const fv_entry *entry, unsigned int vr)
{
    size_t low = 0, high = entry->cls->n_variables;
    while (low < high) {
        size_t middle = low + (high - low) / 2;
        const fv_variable *v = variable_at(entry, middle);
        if (v->vr == vr) return v;
        if (v->vr < vr) low = middle + 1;
        else high = middle;
    }
    return NULL;
}

static const char *type_name(fv_type type)
{
    switch (type) {
    case FV_REAL: return "Real";
    case FV_INTEGER: return "Integer";
    case FV_BOOLEAN: return "Boolean";
    default: return "String";
    }
}

static const char *causality_name(fv_causality causality)
{
    switch (causality) {
    case FV_PARAMETER: return "a fixed parameter";
    case FV_TUNABLE_PARAMETER: return "a tunable parameter";
    case FV_INPUT: return "an input";
    case FV_OUTPUT: return "an output";
    case FV_CALCULATED_PARAMETER: return "a calculated parameter";
    default: return "a local variable";
    }
}

/* May a variable of this causality be set in this phase? */
static int settable(fv_causality causality, fv_phase phase)
{
    switch (causality) {
    case FV_PARAMETER:
        return phase == FV_PHASE_INSTANTIATED || phase == FV_PHASE_INITIALIZATION;
    case FV_TUNABLE_PARAMETER:
    case FV_INPUT:
        return phase == FV_PHASE_INSTANTIATED || phase == FV_PHASE_INITIALIZATION || phase == FV_PHASE_STEP;
    default:
        return 0;
    }
}

fv_status fv_entry_check_access(fv_entry *entry, const char *function, const unsigned int *vr, size_t nvr,
                                const void *values, fv_type type, int set)
{
    size_t i;
    unsigned int phases = set ? (FV_IN(FV_PHASE_INSTANTIATED) | FV_IN(FV_PHASE_INITIALIZATION) | FV_IN(FV_PHASE_STEP))
                              : (FV_IN(FV_PHASE_INITIALIZATION) | FV_IN(FV_PHASE_STEP) | FV_IN(FV_PHASE_TERMINATED)
                                 | FV_IN(FV_PHASE_ERROR));
    if (fv_entry_allowed(entry, function, phases) != FV_OK) return FV_ERROR;
    if (nvr == 0) return FV_OK;
    if (vr == NULL || values == NULL) {
        fv_entry_log(entry, FV_ERROR, "%s: %s is NULL with nvr = %lu", function, vr == NULL ? "vr" : "value",
                     (unsigned long)nvr);
        return FV_ERROR;
    }
    if (nvr > entry->cls->n_variables) {
        fv_entry_log(entry, FV_ERROR, "%s: nvr = %lu is more than the %lu variables of %s", function,
                     (unsigned long)nvr, (unsigned long)entry->cls->n_variables, entry->cls->model_identifier);
        return FV_ERROR;
    }
    for (i = 0; i < nvr; i++) {
        const fv_variable *v = find_variable(entry, vr[i]);
        if (v == NULL) {
            fv_entry_log(entry, FV_ERROR, "%s: no variable has value reference %u", function, vr[i]);
            return FV_ERROR;
        }
        if (v->type != type) {
            fv_entry_log(entry, FV_ERROR, "%s: value reference %u is %s, a %s variable, not %s", function, vr[i],
                         v->name, type_name(v->type), type_name(type));
            return FV_ERROR;
        }
        if (set && !settable(v->causality, entry->phase)) {
            if (v->causality == FV_PARAMETER)
                fv_entry_log(entry, FV_ERROR, "%s: %s is a fixed parameter: it can be set before "
                             "exitInitializationMode only (now in %s)", function, v->name,
                             fv_entry_phase_name(entry->phase));
            else if (v->causality == FV_OUTPUT) /* the Python FMUs' words (fmu/fmi_guard.py _guarded_set) */
                fv_entry_log(entry, FV_ERROR, "%s (value reference %u) cannot be set: its causality is output",
                             v->name, vr[i]);
            else
                fv_entry_log(entry, FV_ERROR, "%s: %s is %s and cannot be set", function, v->name,
                             causality_name(v->causality));
            return FV_ERROR;
        }
    }
    return FV_OK;
}

fv_status fv_entry_no_such_type(fv_entry *entry, const char *function, const unsigned int *vr, size_t nvr,
                                const char *type)
{
    if (fv_entry_allowed(entry, function, FV_ANY_PHASE) != FV_OK) return FV_ERROR;
    if (nvr == 0) return FV_OK;
    if (vr == NULL) {
        fv_entry_log(entry, FV_ERROR, "%s: vr is NULL with nvr = %lu", function, (unsigned long)nvr);
        return FV_ERROR;
    }
    fv_entry_log(entry, FV_ERROR, "%s: %s has no %s variables (value reference %u)", function,
                 entry->cls->model_identifier, type, vr[0]);
    return FV_ERROR;
}

static fv_status worse(fv_status a, fv_status b) { return a > b ? a : b; }

/* A Boolean of either FMI version (value_size bytes: an int or a bool): true when a byte is not 0. */
static int boolean_at(const void *values, size_t value_size, size_t i)
{
    const unsigned char *p = (const unsigned char *)values + i * value_size;
    size_t k;
    for (k = 0; k < value_size; k++)
        if (p[k] != 0) return 1;
    return 0;
}

static void put_boolean(void *values, size_t value_size, size_t i, int value)
{
    unsigned char *p = (unsigned char *)values + i * value_size;
    const int one = 1;
    memset(p, 0, value_size);
    if (value && value_size == sizeof one) memcpy(p, &one, sizeof one);
    else if (value) p[0] = 1;
}

/* The Real, Integer and Boolean accessors: check the whole call, then one model call per value
   reference until one is worse than a Warning. `values` is read only for a setter; value_size
   is the size of one Boolean. */
static fv_status access_each(fv_entry *entry, const char *function, const unsigned int *vr, size_t nvr,
                             void *values, fv_type type, int set, size_t value_size)
{
    const fv_model_class *cls = entry->cls;
    fv_status status = fv_entry_check_access(entry, function, vr, nvr, values, type, set);
    size_t i;
    for (i = 0; status <= FV_WARNING && i < nvr; i++) {
        fv_status one;
        if (type == FV_REAL)
            one = set ? cls->set_real(entry->model, vr[i], ((const double *)values)[i])
                      : cls->get_real(entry->model, vr[i], &((double *)values)[i]);
        else if (type == FV_INTEGER)
            one = set ? cls->set_integer(entry->model, vr[i], ((const int *)values)[i])
                      : cls->get_integer(entry->model, vr[i], &((int *)values)[i]);
        else if (set) {
            one = cls->set_boolean(entry->model, vr[i], boolean_at(values, value_size, i));
        } else {
            int value = 0;
            one = cls->get_boolean(entry->model, vr[i], &value);
            put_boolean(values, value_size, i, value != 0);
        }
        status = worse(status, one);
    }
    return status;
}

fv_status fv_entry_set_real(fv_entry *entry, const char *function, const unsigned int *vr, size_t nvr,
                            const double *values)
{
    return access_each(entry, function, vr, nvr, (void *)values, FV_REAL, 1, 0);
}

fv_status fv_entry_get_real(fv_entry *entry, const char *function, const unsigned int *vr, size_t nvr,
                            double *values)
{
    return access_each(entry, function, vr, nvr, values, FV_REAL, 0, 0);
}

fv_status fv_entry_set_integer(fv_entry *entry, const char *function, const unsigned int *vr, size_t nvr,
                               const int *values)
{
    return access_each(entry, function, vr, nvr, (void *)values, FV_INTEGER, 1, 0);
}

fv_status fv_entry_get_integer(fv_entry *entry, const char *function, const unsigned int *vr, size_t nvr,
                               int *values)
{
    return access_each(entry, function, vr, nvr, values, FV_INTEGER, 0, 0);
}

fv_status fv_entry_set_boolean(fv_entry *entry, const char *function, const unsigned int *vr, size_t nvr,
                               const void *values, size_t value_size)
{
    return access_each(entry, function, vr, nvr, (void *)values, FV_BOOLEAN, 1, value_size);
}

fv_status fv_entry_get_boolean(fv_entry *entry, const char *function, const unsigned int *vr, size_t nvr,
                               void *values, size_t value_size)
{
    return access_each(entry, function, vr, nvr, values, FV_BOOLEAN, 0, value_size);
}

/* strlen bounded by FV_MAX_STRING (C99 has no strnlen). */
static size_t bounded_length(const char *text)
{
    size_t n = 0;
    while (n < FV_MAX_STRING && text[n] != '\0') n++;
    return n;
}

fv_status fv_entry_set_string(fv_entry *entry, const char *function, const unsigned int *vr, size_t nvr,
                              const char *const *values)
{
    fv_status status = fv_entry_check_access(entry, function, vr, nvr, values, FV_STRING, 1);
    size_t i;
    if (status > FV_WARNING) return status;
    for (i = 0; i < nvr; i++) {
        if (values[i] == NULL) {
            fv_entry_log(entry, FV_ERROR, "%s: the value of %s is a NULL pointer", function,
                         find_variable(entry, vr[i])->name);
            return FV_ERROR;
        }
        if (bounded_length(values[i]) >= FV_MAX_STRING) {
            fv_entry_log(entry, FV_ERROR, "%s: the value of %s is longer than %d bytes", function,
                         find_variable(entry, vr[i])->name, FV_MAX_STRING - 1);
            return FV_ERROR;
        }
    }
    for (i = 0; status <= FV_WARNING && i < nvr; i++)
        status = worse(status, entry->cls->set_string(entry->model, vr[i], values[i]));
    return status;
}

fv_status fv_entry_get_string(fv_entry *entry, const char *function, const unsigned int *vr, size_t nvr,
                              const char **values)
{
    fv_status status = fv_entry_check_access(entry, function, vr, nvr, values, FV_STRING, 0);
    size_t i;
    for (i = 0; status <= FV_WARNING && i < nvr; i++) {
        values[i] = NULL;
        status = worse(status, entry->cls->get_string(entry->model, vr[i], &values[i]));
        if (values[i] == NULL) values[i] = "";
    }
    return status;
}

/* ---------------------------------------------------------------------------- life cycle */
static int compare_vr(const fv_entry *entry, size_t a, size_t b)
{
    unsigned int x = entry->cls->variables[a].vr, y = entry->cls->variables[b].vr;
    return x < y ? -1 : x > y;
}

fv_status fv_entry_instantiate(fv_entry *entry, const fv_model_class *cls, const char *token,
                               const char *resource_dir, int logging_on, fv_entry_emit emit,
                               void *layer, fv_entry_alloc alloc, fv_entry_free release)
{
    size_t i, j, n = cls->n_variables;
    memset(entry, 0, sizeof *entry);
    entry->cls = cls;
    entry->token = token;
    entry->emit = emit;
    entry->layer = layer;
    entry->alloc = alloc;
    entry->release = release;
    entry->enabled = logging_on ? ALL_CATEGORIES : ERROR_CATEGORIES;
    entry->phase = FV_PHASE_INSTANTIATED;
    entry->defer_errors = defer_initialization_errors();
    entry->sink.log = model_log;
    entry->sink.env = entry;
    entry->by_vr = (size_t *)alloc(n > 0 ? n : 1, sizeof(size_t));
    entry->rollback = (unsigned char *)alloc(cls->state_size > 0 ? cls->state_size : 1, 1);
    if (entry->by_vr == NULL || entry->rollback == NULL) {
        fv_entry_log(entry, FV_ERROR, "out of memory while instantiating %s", cls->model_identifier);
        fv_entry_free_instance(entry);
        return FV_ERROR;
    }
    /* insertion sort of the variable table by value reference (tens of entries) */
    for (i = 0; i < n; i++) {
        for (j = i; j > 0 && compare_vr(entry, entry->by_vr[j - 1], i) > 0; j--) entry->by_vr[j] = entry->by_vr[j - 1];
        entry->by_vr[j] = i;
    }
    for (i = 1; i < n; i++) {
        if (variable_at(entry, i)->vr == variable_at(entry, i - 1)->vr) {
            fv_entry_log(entry, FV_ERROR, "%s: value reference %u is used by %s and %s", cls->model_identifier,
                         variable_at(entry, i)->vr, variable_at(entry, i - 1)->name, variable_at(entry, i)->name);
            fv_entry_free_instance(entry);
            return FV_ERROR;
        }
    }
    entry->model = cls->instantiate(resource_dir, &entry->sink);
    if (entry->model == NULL) {
        fv_entry_log(entry, FV_ERROR, "%s: the model could not be instantiated%s%s", cls->model_identifier,
                     entry->failure[0] ? ": " : "", entry->failure[0] ? entry->failure : "");
        fv_entry_free_instance(entry);
        return FV_ERROR;
    }
    return FV_OK;
}

struct fv_fmu_state {
    char magic[8];                 /* FV_STATE_MAGIC */
    const fv_model_class *cls;
    fv_fmu_state *next;            /* list of the instance's states */
    size_t size;                   /* bytes of block */
    double time;
    int phase;
    unsigned char *block;
};

static const char FV_STATE_MAGIC[8] = {'f', 'v', 's', 't', 'a', 't', 'e', '1'};

void fv_entry_free_instance(fv_entry *entry)
{
    fv_fmu_state *state = entry->states;
    while (state != NULL) {
        fv_fmu_state *next = state->next;
        memset(state->magic, 0, sizeof state->magic);
        entry->release(state->block);
        entry->release(state);
        state = next;
    }
    entry->states = NULL;
    if (entry->model != NULL) entry->cls->free_instance(entry->model);
    entry->model = NULL;
    if (entry->by_vr != NULL) entry->release(entry->by_vr);
    if (entry->rollback != NULL) entry->release(entry->rollback);
    entry->by_vr = NULL;
    entry->rollback = NULL;
}

/* ---------------------------------------------------------------------------- state machine */
fv_status fv_entry_setup(fv_entry *entry, const char *function, double start_time, int stop_defined,
                         double stop_time)
{
    if (fv_entry_allowed(entry, function, FV_IN(FV_PHASE_INSTANTIATED)) != FV_OK) return FV_ERROR;
    if (!isfinite(start_time)) {
        fv_entry_log(entry, FV_ERROR, "%s: startTime = %g s is not finite", function, start_time);
        return FV_ERROR;
    }
    if (stop_defined && !(isfinite(stop_time) && stop_time >= start_time)) {
        fv_entry_log(entry, FV_ERROR, "%s: stopTime = %g s is not a finite time >= startTime = %g s", function,
                     stop_time, start_time);
        return FV_ERROR;
    }
    entry->start_time = start_time;
    entry->time = start_time;
    entry->stop_time_defined = stop_defined != 0;
    entry->stop_time = stop_time;
    return FV_OK;
}

fv_status fv_entry_enter_initialization(fv_entry *entry, const char *function)
{
    fv_status status;
    if (fv_entry_allowed(entry, function, FV_IN(FV_PHASE_INSTANTIATED)) != FV_OK) return FV_ERROR;
    status = entry->cls->enter_initialization(entry->model, entry->start_time);
    if (status >= FV_ERROR) return status;
    entry->time = entry->start_time;
    entry->phase = FV_PHASE_INITIALIZATION;
    return status;
}

fv_status fv_entry_exit_initialization(fv_entry *entry, const char *function)
{
    fv_status status;
    if (fv_entry_allowed(entry, function, FV_IN(FV_PHASE_INITIALIZATION)) != FV_OK) return FV_ERROR;
    status = entry->cls->exit_initialization(entry->model);
    if (status >= FV_ERROR) {
        entry->phase = status == FV_FATAL ? FV_PHASE_FATAL : FV_PHASE_ERROR;
        return status;
    }
    if (status == FV_DISCARD) {  /* not a status exitInitializationMode may return */
        fv_entry_log(entry, FV_ERROR, "%s: the model refused the initial values (see the messages before)", function);
        entry->phase = FV_PHASE_ERROR;
        return FV_ERROR;
    }
    entry->phase = FV_PHASE_STEP;
    return status;
}

/* Largest |currentCommunicationPoint - FMU time| accepted as the same time [s]. */
static double time_tolerance(double time, double step)
{
    return 1e-9 * (fabs(time) > 1.0 ? fabs(time) : 1.0) + 1e-6 * step;
}

fv_status fv_entry_do_step(fv_entry *entry, const char *function, double current_time, double step_size)
{
    fv_status status;
    size_t size = entry->cls->state_size;
    if (!entry->stepped && entry->deferred[0] != '\0') {
        entry->stepped = 1;
        fv_entry_log(entry, FV_ERROR, "%s refused: %s (a problem before the first doStep, reported then as a "
                     "warning for libcosim)", function, entry->deferred);
        return FV_ERROR;
    }
    entry->stepped = 1;
    if (fv_entry_allowed(entry, function, FV_IN(FV_PHASE_STEP)) != FV_OK) return FV_ERROR;
    if (!isfinite(current_time) || !isfinite(step_size) || !(step_size > 0.0)) {
        fv_entry_log(entry, FV_ERROR, "%s(currentCommunicationPoint = %.17g s, communicationStepSize = %.17g s) "
                     "rejected: the time must be finite and the step finite and > 0", function, current_time, step_size);
        return FV_ERROR;
    }
    if (fabs(current_time - entry->time) > time_tolerance(entry->time, step_size)) {
        fv_entry_log(entry, FV_ERROR, "%s: currentCommunicationPoint = %.17g s is not the FMU's time %.17g s "
                     "(%s; restore an FMU state to go back)", function, current_time, entry->time,
                     current_time > entry->time ? "steps cannot be skipped" : "time cannot go back");
        return FV_ERROR;
    }
    if (entry->stop_time_defined
        && current_time + step_size > entry->stop_time + time_tolerance(entry->stop_time, step_size)) {
        fv_entry_log(entry, FV_ERROR, "%s: the step to %.17g s goes past stopTime = %.17g s", function,
                     current_time + step_size, entry->stop_time);
        return FV_ERROR;
    }
    if (size > 0) memcpy(entry->rollback, entry->cls->state(entry->model), size);
    status = entry->cls->do_step(entry->model, current_time, step_size);
    if (status <= FV_WARNING) {
        entry->time = current_time + step_size;
    } else if (status == FV_DISCARD) {
        /* refused: back to the communication point, bit for bit */
        if (size > 0) memcpy(entry->cls->state(entry->model), entry->rollback, size);
        if (entry->cls->state_restored(entry->model) >= FV_ERROR) {
            entry->phase = FV_PHASE_ERROR;
            return FV_ERROR;
        }
    } else {
        entry->phase = status == FV_FATAL ? FV_PHASE_FATAL : FV_PHASE_ERROR;
    }
    return status;
}

fv_status fv_entry_terminate(fv_entry *entry, const char *function)
{
    if (fv_entry_allowed(entry, function, FV_IN(FV_PHASE_STEP)) != FV_OK) return FV_ERROR;
    entry->phase = FV_PHASE_TERMINATED;
    return FV_OK;
}

fv_status fv_entry_reset(fv_entry *entry, const char *function)
{
    fv_status status;
    if (fv_entry_allowed(entry, function, FV_ANY_PHASE) != FV_OK) return FV_ERROR;
    status = entry->cls->reset(entry->model);
    if (status >= FV_ERROR) {
        entry->phase = status == FV_FATAL ? FV_PHASE_FATAL : FV_PHASE_ERROR;
        return status;
    }
    entry->phase = FV_PHASE_INSTANTIATED;
    entry->time = entry->start_time = 0.0;
    entry->stop_time_defined = 0;
    entry->failure[0] = entry->problem[0] = entry->deferred[0] = '\0';
    entry->stepped = 0;
    return status;
}

/* ---------------------------------------------------------------------------- FMU state */
#define STATE_PHASES (FV_IN(FV_PHASE_INSTANTIATED) | FV_IN(FV_PHASE_INITIALIZATION) | FV_IN(FV_PHASE_STEP) \
                      | FV_IN(FV_PHASE_TERMINATED) | FV_IN(FV_PHASE_ERROR))

/* One of this instance's state objects, or NULL (with a message). A pointer that is not in the
   list is never read. */
static fv_fmu_state *own_state(fv_entry *entry, const char *function, const void *pointer)
{
    fv_fmu_state *state;
    if (pointer == NULL) {
        fv_entry_log(entry, FV_ERROR, "%s: the FMU state is NULL", function);
        return NULL;
    }
    for (state = entry->states; state != NULL; state = state->next)
        if ((const void *)state == pointer) {
            if (memcmp(state->magic, FV_STATE_MAGIC, sizeof state->magic) != 0 || state->cls != entry->cls
                || state->size != entry->cls->state_size) break;
            return state;
        }
    fv_entry_log(entry, FV_ERROR, "%s: %p is not an FMU state of this %s instance (freed, of another instance "
                 "or not a state)", function, pointer, entry->cls->model_identifier);
    return NULL;
}

static fv_fmu_state *new_state(fv_entry *entry)
{
    fv_fmu_state *state = (fv_fmu_state *)entry->alloc(1, sizeof *state);
    if (state == NULL) return NULL;
    state->block = (unsigned char *)entry->alloc(entry->cls->state_size > 0 ? entry->cls->state_size : 1, 1);
    if (state->block == NULL) {
        entry->release(state);
        return NULL;
    }
    memcpy(state->magic, FV_STATE_MAGIC, sizeof state->magic);
    state->cls = entry->cls;
    state->size = entry->cls->state_size;
    state->next = entry->states;
    entry->states = state;
    return state;
}

/* The state object a get or deserialize fills: `existing` (a state returned before, which is
   overwritten) or, when it is NULL, a new one; NULL with a message when neither is possible. */
static fv_fmu_state *state_to_fill(fv_entry *entry, const char *function, void *existing)
{
    fv_fmu_state *state;
    if (existing != NULL) return own_state(entry, function, existing);
    state = new_state(entry);
    if (state == NULL) fv_entry_log(entry, FV_ERROR, "%s: out of memory", function);
    return state;
}

fv_status fv_entry_get_state(fv_entry *entry, const char *function, void **pointer)
{
    fv_fmu_state *state;
    if (fv_entry_allowed(entry, function, STATE_PHASES) != FV_OK) return FV_ERROR;
    if (pointer == NULL) {
        fv_entry_log(entry, FV_ERROR, "%s: the FMUstate argument is NULL", function);
        return FV_ERROR;
    }
    state = state_to_fill(entry, function, *pointer);
    if (state == NULL) return FV_ERROR;
    if (state->size > 0) memcpy(state->block, entry->cls->state(entry->model), state->size);
    state->time = entry->time;
    state->phase = (int)entry->phase;
    *pointer = state;
    return FV_OK;
}

fv_status fv_entry_set_state(fv_entry *entry, const char *function, void *pointer)
{
    fv_fmu_state *state;
    fv_status status;
    size_t size = entry->cls->state_size;
    if (fv_entry_allowed(entry, function, STATE_PHASES) != FV_OK) return FV_ERROR;
    state = own_state(entry, function, pointer);
    if (state == NULL) return FV_ERROR;
    if (size > 0) {
        memcpy(entry->rollback, entry->cls->state(entry->model), size);
        memcpy(entry->cls->state(entry->model), state->block, size);
    }
    status = entry->cls->state_restored(entry->model);
    if (status >= FV_ERROR) {          /* the model cannot use it: keep the state as it was */
        if (size > 0) memcpy(entry->cls->state(entry->model), entry->rollback, size);
        (void)entry->cls->state_restored(entry->model);
        fv_entry_log(entry, FV_ERROR, "%s: the model refused the FMU state; the state is unchanged", function);
        return FV_ERROR;
    }
    entry->time = state->time;
    entry->phase = (fv_phase)state->phase;
    if (entry->phase != FV_PHASE_ERROR) entry->failure[0] = '\0';
    return status;
}

fv_status fv_entry_free_state(fv_entry *entry, const char *function, void **pointer)
{
    fv_fmu_state **link;
    if (pointer == NULL || *pointer == NULL) return FV_OK;   /* FMI: nothing to free */
    for (link = &entry->states; *link != NULL; link = &(*link)->next) {
        if ((void *)*link == *pointer) {
            fv_fmu_state *state = *link;
            *link = state->next;
            memset(state->magic, 0, sizeof state->magic);
            entry->release(state->block);
            entry->release(state);
            *pointer = NULL;
            return FV_OK;
        }
    }
    fv_entry_log(entry, FV_ERROR, "%s: %p is not an FMU state of this %s instance", function, *pointer,
                 entry->cls->model_identifier);
    return FV_ERROR;
}

/* Serialized form: a fixed header, then the POD block.
   magic[8] "FVSER001" | model identifier[64] | token[64] | block size (8 bytes, uint64 LE)
   | time (8 bytes, IEEE double as its uint64 bits LE) | phase (4 bytes LE) | block */
#define SER_MAGIC "FVSER001"
#define SER_NAME 64
#define SER_HEADER (8 + SER_NAME + SER_NAME + 8 + 8 + 4)

static void put_u64(unsigned char *p, unsigned long long v)
{
    int i;
    for (i = 0; i < 8; i++) p[i] = (unsigned char)(v >> (8 * i));
}

static unsigned long long get_u64(const unsigned char *p)
{
    unsigned long long v = 0;
    int i;
    for (i = 7; i >= 0; i--) v = (v << 8) | p[i];
    return v;
}

static void put_name(unsigned char *p, const char *name)
{
    size_t n = strlen(name);
    memset(p, 0, SER_NAME);
    memcpy(p, name, n < SER_NAME - 1 ? n : SER_NAME - 1);
}

static int same_name(const unsigned char *p, const char *name)
{
    unsigned char expected[SER_NAME];
    put_name(expected, name);
    return memcmp(p, expected, SER_NAME) == 0;
}

fv_status fv_entry_serialized_size(fv_entry *entry, const char *function, void *pointer, size_t *size)
{
    fv_fmu_state *state;
    if (fv_entry_allowed(entry, function, STATE_PHASES) != FV_OK) return FV_ERROR;
    state = own_state(entry, function, pointer);
    if (state == NULL) return FV_ERROR;
    if (size == NULL) {
        fv_entry_log(entry, FV_ERROR, "%s: the size argument is NULL", function);
        return FV_ERROR;
    }
    *size = SER_HEADER + state->size;
    return FV_OK;
}

fv_status fv_entry_serialize(fv_entry *entry, const char *function, void *pointer, char *bytes, size_t size)
{
    fv_fmu_state *state;
    unsigned char *p = (unsigned char *)bytes;
    unsigned long long bits;
    if (fv_entry_allowed(entry, function, STATE_PHASES) != FV_OK) return FV_ERROR;
    state = own_state(entry, function, pointer);
    if (state == NULL) return FV_ERROR;
    if (bytes == NULL || size != SER_HEADER + state->size) {
        fv_entry_log(entry, FV_ERROR, "%s: the buffer is %s (size %lu, the state needs %lu bytes)", function,
                     bytes == NULL ? "NULL" : "of the wrong size", (unsigned long)size,
                     (unsigned long)(SER_HEADER + state->size));
        return FV_ERROR;
    }
    memcpy(p, SER_MAGIC, 8);
    put_name(p + 8, entry->cls->model_identifier);
    put_name(p + 8 + SER_NAME, entry->token);
    put_u64(p + 8 + 2 * SER_NAME, (unsigned long long)state->size);
    memcpy(&bits, &state->time, sizeof bits);
    put_u64(p + 16 + 2 * SER_NAME, bits);
    p[24 + 2 * SER_NAME] = (unsigned char)state->phase;
    p[25 + 2 * SER_NAME] = p[26 + 2 * SER_NAME] = p[27 + 2 * SER_NAME] = 0;
    if (state->size > 0) memcpy(p + SER_HEADER, state->block, state->size);
    return FV_OK;
}

fv_status fv_entry_deserialize(fv_entry *entry, const char *function, const char *bytes, size_t size,
                               void **pointer)
{
    const unsigned char *p = (const unsigned char *)bytes;
    fv_fmu_state *state;
    unsigned long long bits, block;
    int phase;
    if (fv_entry_allowed(entry, function, STATE_PHASES) != FV_OK) return FV_ERROR;
    if (pointer == NULL || (bytes == NULL && size > 0)) {
        fv_entry_log(entry, FV_ERROR, "%s: %s is NULL", function, pointer == NULL ? "the FMUstate argument" : "serializedState");
        return FV_ERROR;
    }
    if (size < SER_HEADER || memcmp(p, SER_MAGIC, 8) != 0) {
        fv_entry_log(entry, FV_ERROR, "%s: the %lu bytes are not a serialized flexvehicle FMU state", function,
                     (unsigned long)size);
        return FV_ERROR;
    }
    if (!same_name(p + 8, entry->cls->model_identifier) || !same_name(p + 8 + SER_NAME, entry->token)) {
        fv_entry_log(entry, FV_ERROR, "%s: the serialized state is of another FMU (model %.63s) or another build of "
                     "%s (instantiation token differs)", function, (const char *)(p + 8), entry->cls->model_identifier);
        return FV_ERROR;
    }
    block = get_u64(p + 8 + 2 * SER_NAME);
    phase = p[24 + 2 * SER_NAME];
    if (block != (unsigned long long)entry->cls->state_size || size != SER_HEADER + entry->cls->state_size
        || phase > FV_PHASE_ERROR) {
        fv_entry_log(entry, FV_ERROR, "%s: the serialized state is truncated or malformed (%lu bytes)", function,
                     (unsigned long)size);
        return FV_ERROR;
    }
    state = state_to_fill(entry, function, *pointer);
    if (state == NULL) return FV_ERROR;
    bits = get_u64(p + 16 + 2 * SER_NAME);
    memcpy(&state->time, &bits, sizeof bits);
    state->phase = phase;
    if (state->size > 0) memcpy(state->block, p + SER_HEADER, state->size);
    *pointer = state;
    return FV_OK;
}

/* ---------------------------------------------------------------------------- resources */
static int lower(int c) { return (c >= 'A' && c <= 'Z') ? c - 'A' + 'a' : c; }

static int starts_with_nocase(const char *text, const char *prefix)
{
    for (; *prefix; text++, prefix++)
        if (lower((unsigned char)*text) != *prefix) return 0;
    return 1;
}

static int hex_value(int c)
{
    if (c >= '0' && c <= '9') return c - '0';
    c = lower(c);
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    return -1;
}

int fv_entry_resource_path(const char *location, char *path, size_t path_size, char *why, size_t why_size)
{
    const char *p;
    size_t n = 0;
    if (location == NULL || location[0] == '\0') {
        (void)snprintf(why, why_size, "no resource location was given");
        return -1;
    }
    if (starts_with_nocase(location, "file:")) {
        p = location + 5;
        if (p[0] == '/' && p[1] == '/') {          /* an authority: empty or localhost */
            const char *host = p + 2, *end = host;
            while (*end && *end != '/') end++;
            if (!(end == host || (end - host == 9 && starts_with_nocase(host, "localhost")))) {
                (void)snprintf(why, why_size, "the resource location %.200s names the host %.*s: only local files "
                               "(file:///path or file://localhost/path) are supported", location,
                               (int)(end - host > 100 ? 100 : end - host), host);
                return -1;
            }
            p = end;
        }
        if (*p != '/') {
            (void)snprintf(why, why_size, "the resource location %.200s is not an absolute file URI", location);
            return -1;
        }
#if defined(_WIN32)
        /* file:///C:/dir -> C:/dir */
        if (((p[1] >= 'A' && p[1] <= 'Z') || (p[1] >= 'a' && p[1] <= 'z')) && (p[2] == ':' || p[2] == '|')) p++;
#endif
        for (; *p && *p != '?' && *p != '#'; p++) {
            int c = (unsigned char)*p;
            if (c == '%') {
                int high = hex_value((unsigned char)p[1]), low = high < 0 ? -1 : hex_value((unsigned char)p[2]);
                if (high < 0 || low < 0 || (high == 0 && low == 0)) {
                    (void)snprintf(why, why_size, "the resource location %.200s has an invalid percent escape",
                                   location);
                    return -1;
                }
                c = high * 16 + low;
                p += 2;
            }
            if (n + 1 >= path_size) {
                (void)snprintf(why, why_size, "the resource location is longer than %lu bytes",
                               (unsigned long)path_size - 1);
                return -1;
            }
            path[n++] = (char)c;
        }
    } else {                                       /* a plain path (FMI 3.0 resourcePath) */
        for (p = location; *p; p++) {
            if (n + 1 >= path_size) {
                (void)snprintf(why, why_size, "the resource path is longer than %lu bytes", (unsigned long)path_size - 1);
                return -1;
            }
            path[n++] = *p;
        }
    }
    while (n > 1 && (path[n - 1] == '/' || path[n - 1] == '\\')) n--;
    path[n] = '\0';
    return 0;
}
