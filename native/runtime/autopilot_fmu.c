/*
 * autopilot_fmu.c -- the Autopilot model class: the C twin of the Python slave
 * fmu/autopilot_fmu.py (with fmu/fmi_guard.py), over autopilot.c.
 *
 * Variables (value references as the pythonfmu FMU numbers them)
 *   0..9   parameters rate_gain [s], roll_gain [s], sample_period [s], notch_frequency [Hz],
 *          notch_zero_damping, notch_pole_damping, actuator_frequency [Hz], actuator_damping,
 *          fin_limit [rad], fin_rate_limit [rad/s]
 *   10..12 inputs imu_p, imu_q, imu_r [rad/s]
 *   13..18 outputs fin_pitch, fin_yaw, fin_roll [rad] (actuator positions),
 *          fin_pitch_command, fin_yaw_command, fin_roll_command [rad] (held commands)
 *   appended (issue 18; the variables above keep their value references):
 *   19..27 parameters schedule_pressure_1..4 [Pa], attitude_gain_1..4 [1], attitude_washout [s]
 *   28, 29 inputs dynamic_pressure [Pa] (the schedule's argument), fin_pitch_injection [rad]
 *          (added to the pitch command at the actuator input)
 *
 * Behaviour (as the Python FMU): samples at t_k = k sample_period from the start, commands held
 * in between, the inputs set for t used by every sample inside doStep(t, h); outputs are the state
 * at the end of the step (no direct feedthrough). An invalid parameter: FV_ERROR at
 * exit_initialization naming it and its value, outputs NaN, every doStep FV_ERROR. A NaN or
 * infinite input: the setter returns FV_DISCARD naming it, and doStep returns FV_DISCARD
 * with the Python FMU's message, the state unchanged, until a finite value is set. A parameter
 * set after initialization is ignored with FV_WARNING.
 *
 * State: everything mutable is in ap_state (the POD block); the instance adds only a cache of the
 * exact actuator matrices, keyed by the values it was computed from.
 */
#include "autopilot_fmu.h"
#include "autopilot.h"
#include "pyrepr.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define AP_MESSAGE_SIZE 1024
#define VR_FIRST_INPUT 10
#define VR_FIRST_OUTPUT 13
#define VR_FIRST_OUTER_PARAMETER 19
#define VR_FIRST_APPENDED_INPUT 28
#define N_SCALAR_PARAMETERS 10
#define N_ORIGINAL_INPUTS 3

static const fv_variable VARIABLES[] = {
    {0, "rate_gain", FV_REAL, FV_PARAMETER},
    {1, "roll_gain", FV_REAL, FV_PARAMETER},
    {2, "sample_period", FV_REAL, FV_PARAMETER},
    {3, "notch_frequency", FV_REAL, FV_PARAMETER},
    {4, "notch_zero_damping", FV_REAL, FV_PARAMETER},
    {5, "notch_pole_damping", FV_REAL, FV_PARAMETER},
    {6, "actuator_frequency", FV_REAL, FV_PARAMETER},
    {7, "actuator_damping", FV_REAL, FV_PARAMETER},
    {8, "fin_limit", FV_REAL, FV_PARAMETER},
    {9, "fin_rate_limit", FV_REAL, FV_PARAMETER},
    {10, "imu_p", FV_REAL, FV_INPUT},
    {11, "imu_q", FV_REAL, FV_INPUT},
    {12, "imu_r", FV_REAL, FV_INPUT},
    {13, "fin_pitch", FV_REAL, FV_OUTPUT},
    {14, "fin_yaw", FV_REAL, FV_OUTPUT},
    {15, "fin_roll", FV_REAL, FV_OUTPUT},
    {16, "fin_pitch_command", FV_REAL, FV_OUTPUT},
    {17, "fin_yaw_command", FV_REAL, FV_OUTPUT},
    {18, "fin_roll_command", FV_REAL, FV_OUTPUT},
    {19, "schedule_pressure_1", FV_REAL, FV_PARAMETER},
    {20, "schedule_pressure_2", FV_REAL, FV_PARAMETER},
    {21, "schedule_pressure_3", FV_REAL, FV_PARAMETER},
    {22, "schedule_pressure_4", FV_REAL, FV_PARAMETER},
    {23, "attitude_gain_1", FV_REAL, FV_PARAMETER},
    {24, "attitude_gain_2", FV_REAL, FV_PARAMETER},
    {25, "attitude_gain_3", FV_REAL, FV_PARAMETER},
    {26, "attitude_gain_4", FV_REAL, FV_PARAMETER},
    {27, "attitude_washout", FV_REAL, FV_PARAMETER},
    {28, "dynamic_pressure", FV_REAL, FV_INPUT},
    {29, "fin_pitch_injection", FV_REAL, FV_INPUT},
};
#define N_VARIABLES (sizeof VARIABLES / sizeof VARIABLES[0])

/* FMU names of the parameter slots (fv_autopilot_parameter_slot order), then of the whole
   schedule, as fmu/autopilot_fmu.py's autopilot_parameters renames Python's messages */
static const char *const PARAMETER_NAMES[FV_AUTOPILOT_N_NAMES] = {
    "rate_gain", "roll_gain", "sample_period", "notch_frequency", "notch_zero_damping",
    "notch_pole_damping", "actuator_frequency", "actuator_damping", "fin_limit", "fin_rate_limit",
    "schedule_pressure_1", "schedule_pressure_2", "schedule_pressure_3", "schedule_pressure_4",
    "attitude_gain_1", "attitude_gain_2", "attitude_gain_3", "attitude_gain_4", "attitude_washout",
    "schedule_pressure_1..4"};
/* inputs in flexvehicle.autopilot.INPUT_NAMES order, their value references and units */
static const char *const INPUT_NAMES[FV_AUTOPILOT_N_INPUTS] = {"imu_p", "imu_q", "imu_r", "dynamic_pressure",
                                                               "fin_pitch_injection"};
static const char *const INPUT_UNITS[FV_AUTOPILOT_N_INPUTS] = {"rad/s", "rad/s", "rad/s", "Pa", "rad"};

/* The POD block: everything an FMU state holds. */
typedef struct {
    fv_autopilot_parameters parameters;  /* as set */
    fv_autopilot_parameters applied;     /* validated at exit_initialization */
    double state[FV_AUTOPILOT_STATE_SIZE];
    double inputs[FV_AUTOPILOT_N_INPUTS]; /* imu_p, imu_q, imu_r, dynamic_pressure, fin_pitch_injection */
    double time_s;
    int initialized;
    int has_problem;
    char problem[AP_MESSAGE_SIZE];
} ap_state;

typedef struct {
    ap_state s;
    fv_log_sink sink;
    fv_autopilot_cache cache;
} ap_instance;

static fv_status report(ap_instance *m, fv_status status, const char *message)
{
    const char *category = status == FV_ERROR || status == FV_FATAL ? FV_LOG_ERROR
                           : status == FV_DISCARD                     ? FV_LOG_DISCARD
                           : status == FV_WARNING                     ? FV_LOG_WARNING
                                                                      : FV_LOG_INFO;
    fv_log(&m->sink, status, category, "%s", message);
    return status;
}

/* the parameter slot of a value reference, or -1 */
static int parameter_index(unsigned int vr)
{
    if (vr < N_SCALAR_PARAMETERS) {
        return (int)vr;
    }
    if (vr >= VR_FIRST_OUTER_PARAMETER && vr < VR_FIRST_APPENDED_INPUT) {
        return (int)(vr - VR_FIRST_OUTER_PARAMETER) + N_SCALAR_PARAMETERS;
    }
    return -1;
}

/* the input index (INPUT_NAMES) of a value reference, or -1 */
static int input_index(unsigned int vr)
{
    if (vr >= VR_FIRST_INPUT && vr < VR_FIRST_OUTPUT) {
        return (int)(vr - VR_FIRST_INPUT);
    }
    if (vr >= VR_FIRST_APPENDED_INPUT && vr < N_VARIABLES) {
        return (int)(vr - VR_FIRST_APPENDED_INPUT) + N_ORIGINAL_INPUTS;
    }
    return -1;
}

static void ap_defaults(ap_state *s)
{
    memset(s, 0, sizeof *s);
    fv_autopilot_defaults(&s->parameters);
    fv_autopilot_defaults(&s->applied);
}

static void *ap_instantiate(const char *resource_dir, const fv_log_sink *sink)
{
    ap_instance *m = (ap_instance *)calloc(1, sizeof *m);
    (void)resource_dir;
    if (m == NULL) {
        fv_log(sink, FV_ERROR, FV_LOG_ERROR, "Autopilot: out of memory");
        return NULL;
    }
    if (sink != NULL) {
        m->sink = *sink;
    }
    ap_defaults(&m->s);
    return m;
}

static void ap_free(void *instance)
{
    free(instance);
}

static fv_status ap_reset(void *instance)
{
    ap_instance *m = (ap_instance *)instance;
    ap_defaults(&m->s);
    m->cache.valid = 0;
    return FV_OK;
}

static fv_status unknown(ap_instance *m, const char *call, unsigned int vr)
{
    char message[AP_MESSAGE_SIZE];
    fv_format(message, sizeof message, "Autopilot: %s of value reference %u (%s) is not possible", call, vr,
                vr < N_VARIABLES ? VARIABLES[vr].name : "(unknown)");
    return report(m, FV_ERROR, message);
}

static fv_status ap_set_real(void *instance, unsigned int vr, double value)
{
    ap_instance *m = (ap_instance *)instance;
    ap_state *s = &m->s;
    char text[FV_REPR_SIZE], message[AP_MESSAGE_SIZE];
    const int parameter = parameter_index(vr), input = input_index(vr);
    if (parameter >= 0) {
        if (s->initialized) {
            fv_repr_double(value, text, sizeof text);
            fv_format(message, sizeof message,
                        "%s = %s ignored: %s is a fixed parameter and cannot change after initialization",
                        PARAMETER_NAMES[parameter], text, PARAMETER_NAMES[parameter]);
            return report(m, FV_WARNING, message);
        }
        *fv_autopilot_parameter_slot(&s->parameters, (unsigned int)parameter) = value;
        return FV_OK;
    }
    if (input >= 0) {
        s->inputs[input] = value;
        if (!isfinite(value)) {
            fv_repr_double(value, text, sizeof text);
            fv_format(message, sizeof message,
                        "input %s = %s %s is not finite: doSteps are refused until it is set to a finite value",
                        INPUT_NAMES[input], text, INPUT_UNITS[input]);
            return report(m, FV_DISCARD, message);
        }
        return FV_OK;
    }
    return unknown(m, "set_real", vr);
}

static fv_status ap_get_real(void *instance, unsigned int vr, double *value)
{
    ap_instance *m = (ap_instance *)instance;
    ap_state *s = &m->s;
    const int parameter = parameter_index(vr), input = input_index(vr);
    if (parameter >= 0) {
        *value = *fv_autopilot_parameter_slot(&s->parameters, (unsigned int)parameter);
        return FV_OK;
    }
    if (input >= 0) {
        *value = s->inputs[input];
        return FV_OK;
    }
    if (vr >= VR_FIRST_OUTPUT && vr < VR_FIRST_OUTER_PARAMETER) {
        double outputs[6];
        fv_autopilot_outputs(s->state, outputs);
        *value = s->has_problem ? NAN : outputs[vr - VR_FIRST_OUTPUT];
        return FV_OK;
    }
    return unknown(m, "get_real", vr);
}

static fv_status ap_set_integer(void *instance, unsigned int vr, int value)
{
    (void)value;
    return unknown((ap_instance *)instance, "set_integer", vr);
}

static fv_status ap_get_integer(void *instance, unsigned int vr, int *value)
{
    (void)value;
    return unknown((ap_instance *)instance, "get_integer", vr);
}

static fv_status ap_set_boolean(void *instance, unsigned int vr, int value)
{
    (void)value;
    return unknown((ap_instance *)instance, "set_boolean", vr);
}

static fv_status ap_get_boolean(void *instance, unsigned int vr, int *value)
{
    (void)value;
    return unknown((ap_instance *)instance, "get_boolean", vr);
}

static fv_status ap_set_string(void *instance, unsigned int vr, const char *value)
{
    (void)value;
    return unknown((ap_instance *)instance, "set_string", vr);
}

static fv_status ap_get_string(void *instance, unsigned int vr, const char **value)
{
    (void)value;
    return unknown((ap_instance *)instance, "get_string", vr);
}

static fv_status ap_enter_initialization(void *instance, double start_time)
{
    ap_instance *m = (ap_instance *)instance;
    if (isfinite(start_time)) {
        m->s.time_s = start_time;
        return FV_OK;
    }
    {
        char message[AP_MESSAGE_SIZE], text[FV_REPR_SIZE];
        fv_repr_double(start_time, text, sizeof text);
        fv_format(message, sizeof message, "startTime = %s s is not finite; using 0 s", text);
        return report(m, FV_ERROR, message);
    }
}

/* autopilot_parameters() of the Python FMU, then AutopilotParameters.validated with FMU names */
static fv_status ap_exit_initialization(void *instance)
{
    ap_instance *m = (ap_instance *)instance;
    ap_state *s = &m->s;
    char reason[AP_MESSAGE_SIZE], text[FV_REPR_SIZE];
    unsigned int k;
    s->has_problem = 0;
    s->problem[0] = '\0';
    for (k = 0; k < FV_AUTOPILOT_N_PARAMETERS; ++k) {
        const double value = *fv_autopilot_parameter_slot(&s->parameters, k);
        if (!isfinite(value)) {
            fv_repr_double(value, text, sizeof text);
            fv_format(s->problem, sizeof s->problem, "invalid parameter: %s = %s must be a finite number",
                        PARAMETER_NAMES[k], text);
            s->has_problem = 1;
            break;
        }
    }
    if (!s->has_problem && fv_autopilot_validate(&s->parameters, PARAMETER_NAMES, reason, sizeof reason) != 0) {
        fv_format(s->problem, sizeof s->problem, "invalid parameter: %s", reason);
        s->has_problem = 1;
    }
    if (!s->has_problem) {
        s->applied = s->parameters;
        memset(s->state, 0, sizeof s->state);
    }
    s->initialized = 1;
    return s->has_problem ? report(m, FV_ERROR, s->problem) : FV_OK;
}

static fv_status ap_do_step(void *instance, double current_time, double step_size)
{
    ap_instance *m = (ap_instance *)instance;
    ap_state *s = &m->s;
    char message[AP_MESSAGE_SIZE], t[FV_REPR_SIZE], h[FV_REPR_SIZE], reason[AP_MESSAGE_SIZE];
    double next[FV_AUTOPILOT_STATE_SIZE];
    int k;
    if (s->has_problem) {
        return report(m, FV_ERROR, s->problem);
    }
    fv_repr_double(current_time, t, sizeof t);
    if (!(isfinite(current_time) && isfinite(step_size) && step_size >= 0.0)) {
        fv_repr_double(step_size, h, sizeof h);
        fv_format(message, sizeof message,
                    "doStep(currentCommunicationPoint = %s s, communicationStepSize = %s s) rejected: a time must be "
                    "finite and a step >= 0",
                    t, h);
        return report(m, FV_ERROR, message);
    }
    for (k = 0; k < FV_AUTOPILOT_N_INPUTS; ++k) {
        if (!isfinite(s->inputs[k])) {
            char value[FV_REPR_SIZE];
            fv_repr_double(s->inputs[k], value, sizeof value);
            fv_format(message, sizeof message, "doStep at t = %s s rejected: input %s = %s is not finite", t,
                        INPUT_NAMES[k], value);
            return report(m, FV_DISCARD, message);
        }
    }
    if (!(step_size / s->applied.sample_period_s <= 1000000.0 + 0.5)) { /* limits.MAX_SAMPLES_PER_STEP */
        char period[FV_REPR_SIZE];
        fv_repr_double(step_size, h, sizeof h);
        fv_repr_double(s->applied.sample_period_s, period, sizeof period);
        fv_format(message, sizeof message,
                    "doStep at t = %s s rejected: an interval of %s s would take more than 1000000 samples of "
                    "sample_period = %s s; use shorter intervals or a longer sample period", t, h, period);
        return report(m, FV_DISCARD, message);
    }
    memcpy(next, s->state, sizeof next);
    if (fv_autopilot_step(next, s->inputs, FV_AUTOPILOT_N_INPUTS, &s->applied, step_size, &m->cache, reason, sizeof reason) != 0) {
        fv_format(message, sizeof message, "doStep at t = %s s rejected: %s", t, reason);
        return report(m, FV_DISCARD, message);
    }
    for (k = 0; k < FV_AUTOPILOT_STATE_SIZE; ++k) {
        if (!isfinite(next[k])) {
            fv_format(message, sizeof message,
                        "autopilot state became non-finite in the step from t = %s s; the state stays at the start of "
                        "the step",
                        t);
            return report(m, FV_DISCARD, message);
        }
    }
    memcpy(s->state, next, sizeof next);
    s->time_s = current_time + step_size;
    return FV_OK;
}

static void *ap_state_block(void *instance)
{
    return &((ap_instance *)instance)->s;
}

static fv_status ap_state_restored(void *instance)
{
    ap_instance *m = (ap_instance *)instance;
    m->s.problem[sizeof m->s.problem - 1] = '\0';
    return FV_OK;
}

const fv_model_class fv_autopilot_class = {
    "Autopilot",
    "{3689c78b-4038-547a-85b7-163209ae7344}",
    VARIABLES,
    N_VARIABLES,
    sizeof(ap_state),
    ap_instantiate,
    ap_free,
    ap_reset,
    ap_set_real,
    ap_get_real,
    ap_set_integer,
    ap_get_integer,
    ap_set_boolean,
    ap_get_boolean,
    ap_set_string,
    ap_get_string,
    ap_enter_initialization,
    ap_exit_initialization,
    ap_do_step,
    ap_state_block,
    ap_state_restored,
};
