/*
 * wind_fmu.c -- the Wind model class: the C twin of the Python slave fmu/wind_fmu.py (with
 * fmu/fmi_guard.py), over wind.c.
 *
 * Variables (value references as the pythonfmu FMU numbers them)
 *   0..11  Real parameters sigma_u, sigma_v, sigma_w [m/s], length_u, length_v, length_w [m],
 *          mean_wind_north, mean_wind_east, mean_wind_down [m/s], gust_amplitude [m/s],
 *          gust_length [m], gust_start [m]
 *   12..14 Integer parameters turbulence (0..3), seed (>= 0), gust_direction (1 u, 2 v, 3 w)
 *   15..18 inputs airspeed [m/s], altitude [m], flight_path_angle, heading [rad]
 *   19..24 outputs wind_north, wind_east, wind_down, turbulence_u, turbulence_v, turbulence_w [m/s]
 *
 * Behaviour (as the Python FMU): doStep(t, H) advances the field by airspeed * H with the scales
 * at the altitude input and holds the path angles of t for the NED outputs at t + H (no direct
 * feedthrough); in initialization mode the outputs are those of the field of the current
 * parameters with the current angle inputs. The field starts from its stationary distribution at
 * the altitude of exit_initialization. An invalid parameter: FV_ERROR at exit_initialization
 * naming it and its value (the Python FMU's message), outputs NaN, every doStep FV_ERROR. A NaN or
 * infinite input, or a negative airspeed: that doStep returns FV_DISCARD naming it, the field
 * unchanged. A parameter set after initialization is ignored with FV_WARNING.
 *
 * Random numbers: the Python FMU draws from numpy's PCG64 (ziggurat normals), which is not
 * reimplemented here; this FMU has its own portable generator (xoshiro256** seeded by
 * splitmix64, Marsaglia's polar normals), five normals per advance after five for the initial
 * state, like flexvehicle.turbulence. The same seed gives this FMU the same field bit for bit; the
 * field has the Dryden statistics of the Python one (tests/test_runtime_wind.py checks its
 * variance and spectrum), not its sample path.
 *
 * State: everything mutable is in wd_state (the POD block), the generator included.
 */
#include "wind_fmu.h"
#include "pyrepr.h"
#include "wind.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define WD_MESSAGE_SIZE 1024
#define N_REAL_PARAMETERS 12
#define N_INTEGER_PARAMETERS 3
#define N_INPUTS 4
#define N_OUTPUTS 6
#define VR_FIRST_INTEGER 12
#define VR_FIRST_INPUT 15
#define VR_FIRST_OUTPUT 19

static const fv_variable VARIABLES[] = {
    {0, "sigma_u", FV_REAL, FV_PARAMETER},
    {1, "sigma_v", FV_REAL, FV_PARAMETER},
    {2, "sigma_w", FV_REAL, FV_PARAMETER},
    {3, "length_u", FV_REAL, FV_PARAMETER},
    {4, "length_v", FV_REAL, FV_PARAMETER},
    {5, "length_w", FV_REAL, FV_PARAMETER},
    {6, "mean_wind_north", FV_REAL, FV_PARAMETER},
    {7, "mean_wind_east", FV_REAL, FV_PARAMETER},
    {8, "mean_wind_down", FV_REAL, FV_PARAMETER},
    {9, "gust_amplitude", FV_REAL, FV_PARAMETER},
    {10, "gust_length", FV_REAL, FV_PARAMETER},
    {11, "gust_start", FV_REAL, FV_PARAMETER},
    {12, "turbulence", FV_INTEGER, FV_PARAMETER},
    {13, "seed", FV_INTEGER, FV_PARAMETER},
    {14, "gust_direction", FV_INTEGER, FV_PARAMETER},
    {15, "airspeed", FV_REAL, FV_INPUT},
    {16, "altitude", FV_REAL, FV_INPUT},
    {17, "flight_path_angle", FV_REAL, FV_INPUT},
    {18, "heading", FV_REAL, FV_INPUT},
    {19, "wind_north", FV_REAL, FV_OUTPUT},
    {20, "wind_east", FV_REAL, FV_OUTPUT},
    {21, "wind_down", FV_REAL, FV_OUTPUT},
    {22, "turbulence_u", FV_REAL, FV_OUTPUT},
    {23, "turbulence_v", FV_REAL, FV_OUTPUT},
    {24, "turbulence_w", FV_REAL, FV_OUTPUT},
};
#define N_VARIABLES (sizeof VARIABLES / sizeof VARIABLES[0])

static const double REAL_STARTS[N_REAL_PARAMETERS] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
static const int INTEGER_STARTS[N_INTEGER_PARAMETERS] = {0, 0, 3};
static const double INPUT_STARTS[N_INPUTS] = {1000.0, 1000.0, 0.0, 0.0};
static const char *const INPUT_UNITS[N_INPUTS] = {"m/s", "m", "rad", "rad"};

/* ------------------------------------------------------------------ the generator */
static uint64_t splitmix64(uint64_t *x)
{
    uint64_t z = (*x += UINT64_C(0x9E3779B97F4A7C15));
    z = (z ^ (z >> 30)) * UINT64_C(0xBF58476D1CE4E5B9);
    z = (z ^ (z >> 27)) * UINT64_C(0x94D049BB133111EB);
    return z ^ (z >> 31);
}

static uint64_t rotl(uint64_t x, int k)
{
    return (x << k) | (x >> (64 - k));
}

static uint64_t next_u64(fv_wind_rng *rng)
{
    uint64_t *s = rng->s;
    const uint64_t result = rotl(s[1] * 5, 7) * 9, t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = rotl(s[3], 45);
    return result;
}

void fv_wind_rng_seed(fv_wind_rng *rng, uint64_t seed)
{
    uint64_t x = seed;
    int i;
    for (i = 0; i < 4; ++i) rng->s[i] = splitmix64(&x);
    rng->has_spare = 0;
    rng->spare = 0.0;
}

double fv_wind_rng_normal(fv_wind_rng *rng)
{
    double u, v, s, f;
    if (rng->has_spare) {
        rng->has_spare = 0;
        return rng->spare;
    }
    do {
        u = 2.0 * ((double)(next_u64(rng) >> 11) * (1.0 / 9007199254740992.0)) - 1.0;
        v = 2.0 * ((double)(next_u64(rng) >> 11) * (1.0 / 9007199254740992.0)) - 1.0;
        s = u * u + v * v;
    } while (s >= 1.0 || s == 0.0);
    f = sqrt(-2.0 * log(s) / s);
    rng->spare = v * f;
    rng->has_spare = 1;
    return u * f;
}

void fv_wind_rng_normals(uint64_t seed, int count, double *out)
{
    fv_wind_rng rng;
    int i;
    fv_wind_rng_seed(&rng, seed);
    for (i = 0; i < count; ++i) out[i] = fv_wind_rng_normal(&rng);
}

/* ------------------------------------------------------------------ the instance */
typedef struct {
    double reals[N_REAL_PARAMETERS];
    int integers[N_INTEGER_PARAMETERS];
    double inputs[N_INPUTS];     /* airspeed, altitude, flight_path_angle, heading */
    fv_wind_field field;
    fv_wind_rng rng;
    double angles[2];            /* held over the last step */
    double time_s;
    int initialized;
    int has_problem;
    char problem[WD_MESSAGE_SIZE];
} wd_state;

typedef struct {
    wd_state s;
    fv_log_sink sink;
} wd_instance;

static fv_status report(wd_instance *m, fv_status status, const char *message)
{
    const char *category = status == FV_ERROR || status == FV_FATAL ? FV_LOG_ERROR
                           : status == FV_DISCARD                     ? FV_LOG_DISCARD
                           : status == FV_WARNING                     ? FV_LOG_WARNING
                                                                      : FV_LOG_INFO;
    fv_log(&m->sink, status, category, "%s", message);
    return status;
}

static void wd_defaults(wd_state *s)
{
    memset(s, 0, sizeof *s);
    memcpy(s->reals, REAL_STARTS, sizeof s->reals);
    memcpy(s->integers, INTEGER_STARTS, sizeof s->integers);
    memcpy(s->inputs, INPUT_STARTS, sizeof s->inputs);
}

/* fmu/wind_fmu.py wind_settings and WindSettings.validated with the FMU's names: 0, or -1 with
   the Python FMU's message (without "invalid parameter: ") in reason */
static int settings_of(const wd_state *s, fv_wind_settings *settings, char *reason, size_t size)
{
    char text[FV_REPR_SIZE];
    int k;
    for (k = 0; k < N_REAL_PARAMETERS; ++k) {
        if (!isfinite(s->reals[k])) {
            fv_repr_double(s->reals[k], text, sizeof text);
            fv_format(reason, size, "%s = %s must be a finite number", VARIABLES[k].name, text);
            return -1;
        }
    }
    for (k = 0; k < 6; ++k) {
        if (s->reals[k] < 0.0) {
            fv_repr_double(s->reals[k], text, sizeof text);
            fv_format(reason, size, "%s = %s must be >= 0 (0: from turbulence and altitude)", VARIABLES[k].name, text);
            return -1;
        }
    }
    if (s->integers[0] < 0 || s->integers[0] > 3) {
        fv_format(reason, size, "turbulence = %d must be 0 (none), 1 (light), 2 (moderate) or 3 (severe)",
                  s->integers[0]);
        return -1;
    }
    if (s->integers[1] < 0) {
        fv_format(reason, size, "seed = %d must be an integer >= 0", s->integers[1]);
        return -1;
    }
    if (s->reals[10] < 0.0) {
        fv_repr_double(s->reals[10], text, sizeof text);
        fv_format(reason, size, "gust_length = %s must be >= 0", text);
        return -1;
    }
    if (s->reals[9] != 0.0 && !(s->reals[10] > 0.0)) {
        fv_repr_double(s->reals[10], text, sizeof text);
        fv_format(reason, size, "gust_length = %s must be > 0 with a gust amplitude", text);
        return -1;
    }
    if (s->integers[2] < 1 || s->integers[2] > 3) {
        fv_format(reason, size, "gust_direction = %d must be 1 (u), 2 (v) or 3 (w)", s->integers[2]);
        return -1;
    }
    memset(settings, 0, sizeof *settings);
    settings->turbulence = s->integers[0];
    for (k = 0; k < 3; ++k) {
        settings->sigma[k] = s->reals[k];
        settings->length[k] = s->reals[3 + k];
        settings->mean[k] = s->reals[6 + k];
    }
    settings->gust_amplitude = s->reals[9];
    settings->gust_length = s->reals[10];
    settings->gust_start = s->reals[11];
    settings->gust_direction = s->integers[2];
    return 0;
}

/* WindField(settings, altitude): the stationary start from five normals of a fresh generator */
static int new_field(const wd_state *s, fv_wind_field *field, fv_wind_rng *rng, char *reason, size_t size)
{
    const double half_root3 = 0.5 * sqrt(3.0), altitude = s->inputs[1];
    double n[5];
    int k;
    memset(field, 0, sizeof *field);
    if (settings_of(s, &field->settings, reason, size) != 0) return -1;
    if (!isfinite(altitude)) {
        char text[FV_REPR_SIZE];
        fv_repr_double(altitude, text, sizeof text);
        fv_format(reason, size, "input altitude = %s m is not finite", text);
        return -1;
    }
    fv_wind_rng_seed(rng, (uint64_t)s->integers[1]);
    for (k = 0; k < 5; ++k) n[k] = fv_wind_rng_normal(rng);
    field->x_u = n[0];
    field->x_v[0] = n[1];
    field->x_v[1] = -0.5 * n[1] + half_root3 * n[2];
    field->x_w[0] = n[3];
    field->x_w[1] = -0.5 * n[3] + half_root3 * n[4];
    fv_wind_scales(&field->settings, altitude, field->scales);
    field->altitude = altitude;
    return 0;
}

static void *wd_instantiate(const char *resource_dir, const fv_log_sink *sink)
{
    wd_instance *m = (wd_instance *)calloc(1, sizeof *m);
    (void)resource_dir;
    if (m == NULL) {
        fv_log(sink, FV_ERROR, FV_LOG_ERROR, "Wind: out of memory");
        return NULL;
    }
    if (sink != NULL) m->sink = *sink;
    wd_defaults(&m->s);
    return m;
}

static void wd_free(void *instance)
{
    free(instance);
}

static fv_status wd_reset(void *instance)
{
    wd_defaults(&((wd_instance *)instance)->s);
    return FV_OK;
}

static fv_status unknown(wd_instance *m, const char *call, unsigned int vr)
{
    char message[WD_MESSAGE_SIZE];
    fv_format(message, sizeof message, "Wind: %s of value reference %u (%s) is not possible", call, vr,
              vr < N_VARIABLES ? VARIABLES[vr].name : "(unknown)");
    return report(m, FV_ERROR, message);
}

static fv_status ignored(wd_instance *m, const char *name, const char *text)
{
    char message[WD_MESSAGE_SIZE];
    fv_format(message, sizeof message, "%s = %s ignored: %s is a fixed parameter and cannot change after initialization",
              name, text, name);
    return report(m, FV_WARNING, message);
}

static fv_status wd_set_real(void *instance, unsigned int vr, double value)
{
    wd_instance *m = (wd_instance *)instance;
    wd_state *s = &m->s;
    if (vr < VR_FIRST_INTEGER) {
        if (s->initialized) {
            char text[FV_REPR_SIZE];
            fv_repr_double(value, text, sizeof text);
            return ignored(m, VARIABLES[vr].name, text);
        }
        s->reals[vr] = value;
        return FV_OK;
    }
    if (vr >= VR_FIRST_INPUT && vr < VR_FIRST_OUTPUT) {
        s->inputs[vr - VR_FIRST_INPUT] = value;   /* doStep refuses a non-finite one */
        return FV_OK;
    }
    return unknown(m, "set_real", vr);
}

/* the outputs: the field's path components, turned by the held (or, in initialization, current) angles */
static fv_status wd_get_real(void *instance, unsigned int vr, double *value)
{
    wd_instance *m = (wd_instance *)instance;
    wd_state *s = &m->s;
    if (vr < VR_FIRST_INTEGER) {
        *value = s->reals[vr];
        return FV_OK;
    }
    if (vr >= VR_FIRST_INPUT && vr < VR_FIRST_OUTPUT) {
        *value = s->inputs[vr - VR_FIRST_INPUT];
        return FV_OK;
    }
    if (vr >= VR_FIRST_OUTPUT && vr < N_VARIABLES) {
        const int index = (int)(vr - VR_FIRST_OUTPUT);
        fv_wind_field field;
        const fv_wind_field *used = &s->field;
        double gamma = s->angles[0], chi = s->angles[1], out[3];
        if (s->has_problem) {
            *value = NAN;
            return FV_OK;
        }
        if (!s->initialized) {   /* initialization mode: the field of the current parameters */
            fv_wind_rng rng;
            char reason[WD_MESSAGE_SIZE], message[WD_MESSAGE_SIZE];
            if (new_field(s, &field, &rng, reason, sizeof reason) != 0) {
                fv_format(message, sizeof message, "invalid parameter: %s", reason);
                report(m, FV_ERROR, message);
                *value = NAN;
                return FV_OK;
            }
            used = &field;
            gamma = s->inputs[2];
            chi = s->inputs[3];
        }
        if (index >= 3) {
            fv_wind_path_components(used, out);
            *value = out[index - 3];
            return FV_OK;
        }
        if (!(isfinite(gamma) && isfinite(chi))) {
            *value = NAN;
            return FV_OK;
        }
        fv_wind_ned(used, gamma, chi, out);
        *value = out[index];
        return FV_OK;
    }
    return unknown(m, "get_real", vr);
}

static fv_status wd_set_integer(void *instance, unsigned int vr, int value)
{
    wd_instance *m = (wd_instance *)instance;
    wd_state *s = &m->s;
    if (vr >= VR_FIRST_INTEGER && vr < VR_FIRST_INPUT) {
        if (s->initialized) {
            char text[FV_REPR_SIZE];
            fv_format(text, sizeof text, "%d", value);
            return ignored(m, VARIABLES[vr].name, text);
        }
        s->integers[vr - VR_FIRST_INTEGER] = value;
        return FV_OK;
    }
    return unknown(m, "set_integer", vr);
}

static fv_status wd_get_integer(void *instance, unsigned int vr, int *value)
{
    wd_instance *m = (wd_instance *)instance;
    if (vr >= VR_FIRST_INTEGER && vr < VR_FIRST_INPUT) {
        *value = m->s.integers[vr - VR_FIRST_INTEGER];
        return FV_OK;
    }
    return unknown(m, "get_integer", vr);
}

static fv_status wd_set_boolean(void *instance, unsigned int vr, int value)
{
    (void)value;
    return unknown((wd_instance *)instance, "set_boolean", vr);
}

static fv_status wd_get_boolean(void *instance, unsigned int vr, int *value)
{
    (void)value;
    return unknown((wd_instance *)instance, "get_boolean", vr);
}

static fv_status wd_set_string(void *instance, unsigned int vr, const char *value)
{
    (void)value;
    return unknown((wd_instance *)instance, "set_string", vr);
}

static fv_status wd_get_string(void *instance, unsigned int vr, const char **value)
{
    (void)value;
    return unknown((wd_instance *)instance, "get_string", vr);
}

static fv_status wd_enter_initialization(void *instance, double start_time)
{
    wd_instance *m = (wd_instance *)instance;
    if (isfinite(start_time)) {
        m->s.time_s = start_time;
        return FV_OK;
    }
    {
        char message[WD_MESSAGE_SIZE], text[FV_REPR_SIZE];
        fv_repr_double(start_time, text, sizeof text);
        fv_format(message, sizeof message, "startTime = %s s is not finite; using 0 s", text);
        return report(m, FV_ERROR, message);
    }
}

static fv_status wd_exit_initialization(void *instance)
{
    wd_instance *m = (wd_instance *)instance;
    wd_state *s = &m->s;
    char reason[WD_MESSAGE_SIZE];
    s->has_problem = 0;
    s->problem[0] = '\0';
    if (new_field(s, &s->field, &s->rng, reason, sizeof reason) != 0) {
        fv_format(s->problem, sizeof s->problem, "invalid parameter: %s", reason);
        s->has_problem = 1;
    } else if (!(isfinite(s->inputs[2]) && isfinite(s->inputs[3]))) {
        char gamma[FV_REPR_SIZE], chi[FV_REPR_SIZE];
        fv_repr_double(s->inputs[2], gamma, sizeof gamma);
        fv_repr_double(s->inputs[3], chi, sizeof chi);
        fv_format(s->problem, sizeof s->problem, "inputs flight_path_angle = %s, heading = %s rad must be finite",
                  gamma, chi);
        s->has_problem = 1;
    } else {
        s->angles[0] = s->inputs[2];
        s->angles[1] = s->inputs[3];
    }
    s->initialized = 1;
    return s->has_problem ? report(m, FV_ERROR, s->problem) : FV_OK;
}

static fv_status wd_do_step(void *instance, double current_time, double step_size)
{
    wd_instance *m = (wd_instance *)instance;
    wd_state *s = &m->s;
    char message[WD_MESSAGE_SIZE], t[FV_REPR_SIZE], value[FV_REPR_SIZE];
    double n[5] = {0.0, 0.0, 0.0, 0.0, 0.0}, distance;
    int k;
    if (s->has_problem) return report(m, FV_ERROR, s->problem);
    fv_repr_double(current_time, t, sizeof t);
    for (k = 0; k < N_INPUTS; ++k) {
        if (!isfinite(s->inputs[k])) {
            fv_repr_double(s->inputs[k], value, sizeof value);
            fv_format(message, sizeof message, "doStep at t = %s s rejected: input %s = %s is not finite", t,
                      VARIABLES[VR_FIRST_INPUT + k].name, value);
            return report(m, FV_DISCARD, message);
        }
    }
    if (s->inputs[0] < 0.0) {
        fv_repr_double(s->inputs[0], value, sizeof value);
        fv_format(message, sizeof message, "doStep at t = %s s rejected: input airspeed = %s %s must be >= 0", t, value,
                  INPUT_UNITS[0]);
        return report(m, FV_DISCARD, message);
    }
    distance = s->inputs[0] * step_size;
    if (distance > 0.0) {
        for (k = 0; k < 5; ++k) n[k] = fv_wind_rng_normal(&s->rng);
    }
    if (fv_wind_advance(&s->field, distance, s->inputs[1], n) < 0) {
        fv_repr_double(distance, value, sizeof value);
        fv_format(message, sizeof message, "doStep at t = %s s rejected: flown distance increment = %s m must be "
                  "finite and >= 0", t, value);
        return report(m, FV_DISCARD, message);
    }
    s->angles[0] = s->inputs[2];
    s->angles[1] = s->inputs[3];
    s->time_s = current_time + step_size;
    return FV_OK;
}

static void *wd_state_block(void *instance)
{
    return &((wd_instance *)instance)->s;
}

static fv_status wd_state_restored(void *instance)
{
    wd_instance *m = (wd_instance *)instance;
    m->s.problem[sizeof m->s.problem - 1] = '\0';
    return FV_OK;
}

const fv_model_class fv_wind_class = {
    "Wind",
    "{5b0c2f61-8d7e-5a43-9c1e-2f4b6a8d0e13}",
    VARIABLES,
    N_VARIABLES,
    sizeof(wd_state),
    wd_instantiate,
    wd_free,
    wd_reset,
    wd_set_real,
    wd_get_real,
    wd_set_integer,
    wd_get_integer,
    wd_set_boolean,
    wd_get_boolean,
    wd_set_string,
    wd_get_string,
    wd_enter_initialization,
    wd_exit_initialization,
    wd_do_step,
    wd_state_block,
    wd_state_restored,
};
