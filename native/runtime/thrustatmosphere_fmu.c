/*
 * thrustatmosphere_fmu.c -- the ThrustAtmosphere model class: the C twin of the Python slave
 * fmu/thrustatmosphere_fmu.py (with fmu/fmi_guard.py), over thrust.c and atmosphere.c.
 *
 * Variables (value references as the pythonfmu FMU numbers them, in registration order)
 *   0 thrust_curve_file (String, parameter; empty = vehicle A motor, 90 kN for 4 s)
 *   1 thrust_scale, 2 ignition_time [s], 3 temperature_offset [K] (Real, parameters)
 *   4 altitude [m] (Real, input)
 *   5 thrust [N], 6 air_density [kg/m3], 7 speed_of_sound [m/s], 8 air_pressure [Pa],
 *   9 air_temperature [K] (Real, outputs), 10 motor_on (Boolean, output)
 *
 * Behaviour (as the Python FMU):
 *  - the outputs are direct functions of the current time and altitude; the time is the start
 *    time of enter_initialization and, after doStep(t, h), t + h;
 *  - the parameters are checked at exit_initialization in the Python order (thrust_scale,
 *    ignition_time, temperature_offset, thrust_curve_file): the first bad one gives FV_ERROR
 *    with "invalid parameter: <name> = <value>...", the outputs read NaN (motor_on false) and
 *    every doStep repeats the error;
 *  - thrust_curve_file: absolute, a file: URI, or relative to the working directory, else to the
 *    resources folder; read with the bounds and messages of flexvehicle.thrust (thrust.c);
 *  - an altitude that is NaN, infinite or outside 0..86000 m: the setter returns FV_DISCARD
 *    with "input altitude = <value> m rejected: ...", the air outputs read NaN and doStep
 *    returns FV_DISCARD with the same message (time unchanged) until a valid altitude is set
 *    (the Python FMU logs the same message with status error at the setter);
 *  - a parameter set after initialization is ignored with FV_WARNING.
 *
 * State: every mutable value is in ta_state (the POD block), including the parameters as set,
 * the resolved curve file and a checksum of the table read from it. The table itself lives in
 * the instance; state_restored reads the file again when the block names another one, and
 * refuses the block if the file no longer gives the same table.
 */
#if !defined(_WIN32) && !defined(_POSIX_C_SOURCE)
#define _POSIX_C_SOURCE 200809L
#endif

#include "thrustatmosphere_fmu.h"
#include "atmosphere.h"
#include "pyrepr.h"
#include "thrust.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>

#define TA_MESSAGE_SIZE 1024
#define TA_PATH_SIZE FV_MAX_STRING /* a resolved curve file name, NUL included */
#define TA_WORK_SIZE (2 * FV_MAX_STRING + 2)

enum {
    VR_THRUST_CURVE_FILE = 0,
    VR_THRUST_SCALE = 1,
    VR_IGNITION_TIME = 2,
    VR_TEMPERATURE_OFFSET = 3,
    VR_ALTITUDE = 4,
    VR_THRUST = 5,
    VR_AIR_DENSITY = 6,
    VR_SPEED_OF_SOUND = 7,
    VR_AIR_PRESSURE = 8,
    VR_AIR_TEMPERATURE = 9,
    VR_MOTOR_ON = 10
};

static const fv_variable VARIABLES[] = {
    {VR_THRUST_CURVE_FILE, "thrust_curve_file", FV_STRING, FV_PARAMETER},
    {VR_THRUST_SCALE, "thrust_scale", FV_REAL, FV_PARAMETER},
    {VR_IGNITION_TIME, "ignition_time", FV_REAL, FV_PARAMETER},
    {VR_TEMPERATURE_OFFSET, "temperature_offset", FV_REAL, FV_PARAMETER},
    {VR_ALTITUDE, "altitude", FV_REAL, FV_INPUT},
    {VR_THRUST, "thrust", FV_REAL, FV_OUTPUT},
    {VR_AIR_DENSITY, "air_density", FV_REAL, FV_OUTPUT},
    {VR_SPEED_OF_SOUND, "speed_of_sound", FV_REAL, FV_OUTPUT},
    {VR_AIR_PRESSURE, "air_pressure", FV_REAL, FV_OUTPUT},
    {VR_AIR_TEMPERATURE, "air_temperature", FV_REAL, FV_OUTPUT},
    {VR_MOTOR_ON, "motor_on", FV_BOOLEAN, FV_OUTPUT},
};
#define N_VARIABLES (sizeof VARIABLES / sizeof VARIABLES[0])

/* The POD block: everything an FMU state holds. */
typedef struct {
    /* parameters as set (applied at exit_initialization) */
    char thrust_curve_file[FV_MAX_STRING];
    double thrust_scale;
    double ignition_time_s;
    double temperature_offset_k;
    /* input */
    double altitude_m;
    /* time and mode */
    double time_s;
    int initialized;
    /* applied at exit_initialization */
    int has_curve_file;                /* 0: vehicle A's motor */
    char curve_path[TA_PATH_SIZE];     /* the resolved file read */
    uint64_t curve_checksum;           /* fv_thrust_curve_checksum of its table */
    double applied_scale;
    double applied_ignition_s;
    double applied_offset_k;
    /* problems */
    int has_problem;                   /* invalid parameter: outputs NaN, doStep refused */
    char problem[TA_MESSAGE_SIZE];
    int has_input_problem;             /* altitude unusable: air NaN, doStep discarded */
    char input_problem[TA_MESSAGE_SIZE];
    /* outputs */
    double thrust_n;
    double air_density;
    double speed_of_sound;
    double air_pressure;
    double air_temperature;
    int motor_on;
} ta_state;

typedef struct {
    ta_state s;
    fv_log_sink sink;
    char *resource_dir;                /* may be NULL */
    fv_thrust_curve curve;             /* the table of loaded_path, or vehicle A */
    int table_loaded;
    char loaded_path[TA_PATH_SIZE];
    uint64_t loaded_checksum;
} ta_instance;

/* ------------------------------------------------------------------------------ helpers */
/* snprintf that cuts long messages silently (a message is one line of at most its buffer) */
static void ta_defaults(ta_state *s)
{
    memset(s, 0, sizeof *s);
    s->thrust_scale = 1.0;
    s->ignition_time_s = 0.0;
    s->temperature_offset_k = 0.0;
    s->altitude_m = 0.0;
    s->time_s = 0.0;
    s->applied_scale = 1.0;
    s->applied_ignition_s = 0.0;
    s->applied_offset_k = 0.0;
}

static void use_vehicle_a(ta_instance *m)
{
    fv_thrust_curve_free(&m->curve);
    fv_thrust_curve_vehicle_a(&m->curve, 1.0, 0.0);
    m->table_loaded = 0;
    m->loaded_path[0] = '\0';
}

/* GuardedSlave.refresh_outputs of the Python slave */
static void refresh_outputs(ta_instance *m)
{
    ta_state *s = &m->s;
    fv_thrust_curve curve = m->curve;
    fv_atmosphere air;
    char reason[TA_MESSAGE_SIZE], value[FV_REPR_SIZE];

    if (s->has_problem) {
        s->thrust_n = NAN;
        s->motor_on = 0;
        s->air_density = s->speed_of_sound = s->air_pressure = s->air_temperature = NAN;
        return;
    }
    curve.thrust_scale = s->applied_scale;
    curve.ignition_time_s = s->applied_ignition_s;
    s->thrust_n = fv_thrust_n(&curve, s->time_s, 0);
    s->motor_on = fv_thrust_n(&curve, s->time_s, 0) > 0.0;
    if (fv_us1976(s->altitude_m, s->applied_offset_k, &air, reason, sizeof reason) != 0) {
        fv_repr_double(s->altitude_m, value, sizeof value);
        fv_format(s->input_problem, sizeof s->input_problem, "input altitude = %s m rejected: %s", value,
                       reason);
        s->has_input_problem = 1;
        s->air_density = s->speed_of_sound = s->air_pressure = s->air_temperature = NAN;
        return;
    }
    s->has_input_problem = 0;
    s->input_problem[0] = '\0';
    s->air_density = air.density_kg_m3;
    s->speed_of_sound = air.speed_of_sound_m_s;
    s->air_pressure = air.pressure_pa;
    s->air_temperature = air.temperature_k;
}

/* str(pathlib.PurePosixPath(path)): no empty or "." parts, no trailing slash, "//" kept.
   Returns 0, or -1 if the result does not fit in out. */
static int normalize_path(const char *path, char *out, size_t size)
{
    size_t i = 0, pos = 0, length = strlen(path), slashes = 0;
    if (size < 3) {
        return -1;
    }
    while (slashes < length && path[slashes] == '/') {
        ++slashes;
    }
    if (slashes == 2) {
        out[pos++] = '/';
        out[pos++] = '/';
    } else if (slashes > 0) {
        out[pos++] = '/';
    }
    i = slashes;
    while (i < length) {
        size_t start = i, part;
        while (i < length && path[i] != '/') {
            ++i;
        }
        part = i - start;
        if (part > 0 && !(part == 1 && path[start] == '.')) {
            int needs_slash = pos > 0 && out[pos - 1] != '/';
            if (pos + part + (size_t)needs_slash + 1 >= size) {
                out[0] = '\0';
                return -1;
            }
            if (needs_slash) {
                out[pos++] = '/';
            }
            memcpy(out + pos, path + start, part);
            pos += part;
        }
        while (i < length && path[i] == '/') {
            ++i;
        }
    }
    if (pos == 0) {
        out[pos++] = '.';
    }
    out[pos] = '\0';
    return 0;
}

static int path_exists(const char *path)
{
    struct stat info;
    return stat(path, &info) == 0;
}

static int hex_value(int c)
{
    if (c >= '0' && c <= '9') {
        return c - '0';
    }
    if (c >= 'a' && c <= 'f') {
        return c - 'a' + 10;
    }
    if (c >= 'A' && c <= 'F') {
        return c - 'A' + 10;
    }
    return -1;
}

/* ThrustAtmosphere._resolve_file: file: URI, ~ (from $HOME), relative to the working
   directory, else to the resources folder; then str(Path(...)). */
static int resolve_file(const ta_instance *m, const char *name, char *out, size_t size)
{
    char path[TA_WORK_SIZE];
    size_t length = strlen(name);
    if (length >= 5 && (name[0] == 'f' || name[0] == 'F') && (name[1] == 'i' || name[1] == 'I')
        && (name[2] == 'l' || name[2] == 'L') && (name[3] == 'e' || name[3] == 'E') && name[4] == ':') {
        /* url2pathname(urlparse(name).path): drop //netloc, ?query and #fragment, unquote %XX */
        const char *p = name + 5, *end;
        size_t pos = 0;
        if (p[0] == '/' && p[1] == '/') {
            p += 2;
            while (*p != '\0' && *p != '/' && *p != '?' && *p != '#') {
                ++p;
            }
        }
        end = p;
        while (*end != '\0' && *end != '?' && *end != '#') {
            ++end;
        }
        while (p < end && pos + 1 < sizeof path) {
            if (*p == '%' && end - p >= 3 && hex_value(p[1]) >= 0 && hex_value(p[2]) >= 0) {
                path[pos++] = (char)(16 * hex_value(p[1]) + hex_value(p[2]));
                p += 3;
            } else {
                path[pos++] = *p++;
            }
        }
        path[pos] = '\0';
        return normalize_path(path, out, size);
    }
    if (name[0] == '~' && (name[1] == '/' || name[1] == '\0') && getenv("HOME") != NULL) {
        /* os.path.expanduser: $HOME without its trailing slashes, then the rest */
        const char *home = getenv("HOME");
        size_t home_length = strlen(home);
        while (home_length > 0 && home[home_length - 1] == '/') {
            --home_length;
        }
        if (home_length + length >= sizeof path) {
            return -1;
        }
        memcpy(path, home, home_length);
        fv_format(path + home_length, sizeof path - home_length, "%s", name + 1);
        if (path[0] == '\0') {
            fv_format(path, sizeof path, "/");
        }
    } else {
        fv_format(path, sizeof path, "%s", name);
    }
    if (path[0] == '/' || path_exists(path) || m->resource_dir == NULL || m->resource_dir[0] == '\0') {
        return normalize_path(path, out, size);
    }
    {
        char *bundled = (char *)malloc(strlen(m->resource_dir) + strlen(path) + 2);
        int status;
        if (bundled == NULL) {
            return normalize_path(path, out, size);
        }
        memcpy(bundled, m->resource_dir, strlen(m->resource_dir));
        bundled[strlen(m->resource_dir)] = '/';
        memcpy(bundled + strlen(m->resource_dir) + 1, path, strlen(path) + 1);
        status = normalize_path(path_exists(bundled) ? bundled : path, out, size);
        free(bundled);
        return status;
    }
}

/* str.strip() of a NUL-terminated string, into out */
static void strip_text(const char *text, char *out, size_t size)
{
    size_t length = strlen(text), n, start = 0, end;
    while (start < length && (n = fv_space_length(text + start, length - start)) > 0) {
        start += n;
    }
    end = length;
    while (end > start) {
        size_t last = end - 1;
        while (last > start && (((unsigned char)text[last]) & 0xC0u) == 0x80u) {
            --last;
        }
        n = fv_space_length(text + last, end - last);
        if (n == 0 || last + n != end) {
            break;
        }
        end = last;
    }
    if (end - start >= size) {
        end = start + size - 1;
    }
    memcpy(out, text + start, end - start);
    out[end - start] = '\0';
}

static fv_status report(ta_instance *m, fv_status status, const char *message)
{
    const char *category = status == FV_ERROR || status == FV_FATAL ? FV_LOG_ERROR
                           : status == FV_DISCARD                     ? FV_LOG_DISCARD
                           : status == FV_WARNING                     ? FV_LOG_WARNING
                                                                      : FV_LOG_INFO;
    fv_log(&m->sink, status, category, "%s", message);
    return status;
}

/* ------------------------------------------------------------------------------ class functions */
static void *ta_instantiate(const char *resource_dir, const fv_log_sink *sink)
{
    ta_instance *m = (ta_instance *)calloc(1, sizeof *m);
    if (m == NULL) {
        fv_log(sink, FV_ERROR, FV_LOG_ERROR, "ThrustAtmosphere: out of memory");
        return NULL;
    }
    if (sink != NULL) {
        m->sink = *sink;
    }
    if (resource_dir != NULL) {
        size_t length = strlen(resource_dir);
        m->resource_dir = (char *)malloc(length + 1);
        if (m->resource_dir == NULL) {
            free(m);
            fv_log(sink, FV_ERROR, FV_LOG_ERROR, "ThrustAtmosphere: out of memory");
            return NULL;
        }
        memcpy(m->resource_dir, resource_dir, length + 1);
        while (length > 1 && m->resource_dir[length - 1] == '/') {
            m->resource_dir[--length] = '\0';
        }
    }
    ta_defaults(&m->s);
    fv_thrust_curve_vehicle_a(&m->curve, 1.0, 0.0);
    refresh_outputs(m);
    return m;
}

static void ta_free(void *instance)
{
    ta_instance *m = (ta_instance *)instance;
    if (m == NULL) {
        return;
    }
    fv_thrust_curve_free(&m->curve);
    free(m->resource_dir);
    free(m);
}

static fv_status ta_reset(void *instance)
{
    ta_instance *m = (ta_instance *)instance;
    ta_defaults(&m->s);
    use_vehicle_a(m);
    refresh_outputs(m);
    return FV_OK;
}

static const char *variable_name(unsigned int vr)
{
    return vr < N_VARIABLES ? VARIABLES[vr].name : "(unknown)";
}

static fv_status unknown(ta_instance *m, const char *call, unsigned int vr)
{
    char message[TA_MESSAGE_SIZE];
    fv_format(message, sizeof message, "ThrustAtmosphere: %s of value reference %u (%s) is not possible",
                   call, vr, variable_name(vr));
    return report(m, FV_ERROR, message);
}

static fv_status fixed_after_initialization(ta_instance *m, unsigned int vr, const char *value_repr)
{
    char message[TA_MESSAGE_SIZE];
    const char *name = variable_name(vr);
    fv_format(message, sizeof message,
                   "%s = %s ignored: %s is a fixed parameter and cannot change after initialization", name,
                   value_repr, name);
    return report(m, FV_WARNING, message);
}

static fv_status ta_set_real(void *instance, unsigned int vr, double value)
{
    ta_instance *m = (ta_instance *)instance;
    ta_state *s = &m->s;
    char text[FV_REPR_SIZE];
    if (vr == VR_THRUST_SCALE || vr == VR_IGNITION_TIME || vr == VR_TEMPERATURE_OFFSET) {
        if (s->initialized) {
            fv_repr_double(value, text, sizeof text);
            return fixed_after_initialization(m, vr, text);
        }
        if (vr == VR_THRUST_SCALE) {
            s->thrust_scale = value;
        } else if (vr == VR_IGNITION_TIME) {
            s->ignition_time_s = value;
        } else {
            s->temperature_offset_k = value;
        }
        return FV_OK;
    }
    if (vr == VR_ALTITUDE) {
        s->altitude_m = value;
        refresh_outputs(m);
        if (s->has_input_problem && !s->has_problem) {
            return report(m, FV_DISCARD, s->input_problem);
        }
        return FV_OK;
    }
    return unknown(m, "set_real", vr);
}

static fv_status ta_get_real(void *instance, unsigned int vr, double *value)
{
    ta_instance *m = (ta_instance *)instance;
    const ta_state *s = &m->s;
    switch (vr) {
    case VR_THRUST_SCALE: *value = s->thrust_scale; return FV_OK;
    case VR_IGNITION_TIME: *value = s->ignition_time_s; return FV_OK;
    case VR_TEMPERATURE_OFFSET: *value = s->temperature_offset_k; return FV_OK;
    case VR_ALTITUDE: *value = s->altitude_m; return FV_OK;
    case VR_THRUST: *value = s->thrust_n; return FV_OK;
    case VR_AIR_DENSITY: *value = s->air_density; return FV_OK;
    case VR_SPEED_OF_SOUND: *value = s->speed_of_sound; return FV_OK;
    case VR_AIR_PRESSURE: *value = s->air_pressure; return FV_OK;
    case VR_AIR_TEMPERATURE: *value = s->air_temperature; return FV_OK;
    default: return unknown(m, "get_real", vr);
    }
}

static fv_status ta_set_integer(void *instance, unsigned int vr, int value)
{
    (void)value;
    return unknown((ta_instance *)instance, "set_integer", vr);
}

static fv_status ta_get_integer(void *instance, unsigned int vr, int *value)
{
    (void)value;
    return unknown((ta_instance *)instance, "get_integer", vr);
}

static fv_status ta_set_boolean(void *instance, unsigned int vr, int value)
{
    (void)value;
    return unknown((ta_instance *)instance, "set_boolean", vr);
}

static fv_status ta_get_boolean(void *instance, unsigned int vr, int *value)
{
    ta_instance *m = (ta_instance *)instance;
    if (vr == VR_MOTOR_ON) {
        *value = m->s.motor_on;
        return FV_OK;
    }
    return unknown(m, "get_boolean", vr);
}

static fv_status ta_set_string(void *instance, unsigned int vr, const char *value)
{
    ta_instance *m = (ta_instance *)instance;
    ta_state *s = &m->s;
    size_t length;
    char message[TA_MESSAGE_SIZE];
    if (vr != VR_THRUST_CURVE_FILE) {
        return unknown(m, "set_string", vr);
    }
    if (value == NULL) {
        value = "";
    }
    length = strlen(value);
    if (s->initialized) {
        char text[512];
        fv_repr_string(value, length, text, sizeof text);
        return fixed_after_initialization(m, vr, text);
    }
    if (length >= FV_MAX_STRING) {
        fv_format(message, sizeof message,
                       "thrust_curve_file: a name of %lu bytes is longer than the limit of %d bytes",
                       (unsigned long)length, FV_MAX_STRING - 1);
        return report(m, FV_ERROR, message);
    }
    memcpy(s->thrust_curve_file, value, length + 1);
    return FV_OK;
}

static fv_status ta_get_string(void *instance, unsigned int vr, const char **value)
{
    ta_instance *m = (ta_instance *)instance;
    if (vr == VR_THRUST_CURVE_FILE) {
        *value = m->s.thrust_curve_file;
        return FV_OK;
    }
    return unknown(m, "get_string", vr);
}

static fv_status ta_enter_initialization(void *instance, double start_time)
{
    ta_instance *m = (ta_instance *)instance;
    fv_status status = FV_OK;
    if (isfinite(start_time)) {
        m->s.time_s = start_time;
    } else {
        char message[TA_MESSAGE_SIZE], text[FV_REPR_SIZE];
        fv_repr_double(start_time, text, sizeof text);
        fv_format(message, sizeof message, "startTime = %s s is not finite; using 0 s", text);
        status = report(m, FV_ERROR, message);
    }
    refresh_outputs(m);
    return status;
}

/* ThrustAtmosphere.initialize: the first invalid parameter, in the Python order. */
static int apply_parameters(ta_instance *m, char *problem, size_t size)
{
    ta_state *s = &m->s;
    char text[FV_REPR_SIZE], reason[TA_MESSAGE_SIZE], name[FV_MAX_STRING], name_repr[1024];
    fv_atmosphere air;
    fv_thrust_curve curve;
    const double scale = s->thrust_scale, ignition = s->ignition_time_s, offset = s->temperature_offset_k;

    if (!(isfinite(scale) && scale >= 0.0 && scale <= 100.0)) { /* flexvehicle.limits.MAX_THRUST_SCALE */
        fv_repr_double(scale, text, sizeof text);
        fv_format(problem, size, "invalid parameter: thrust_scale = %s must be finite and within [0, 100]", text);
        return -1;
    }
    if (!isfinite(ignition)) {
        fv_repr_double(ignition, text, sizeof text);
        fv_format(problem, size, "invalid parameter: ignition_time = %s s must be finite", text);
        return -1;
    }
    if (fv_us1976(0.0, offset, &air, reason, sizeof reason) != 0) {
        fv_repr_double(offset, text, sizeof text);
        fv_format(problem, size, "invalid parameter: temperature_offset = %s K: %s", text, reason);
        return -1;
    }
    strip_text(s->thrust_curve_file, name, sizeof name);
    if (name[0] != '\0') {
        char path[TA_PATH_SIZE];
        fv_repr_string(name, strlen(name), name_repr, sizeof name_repr);
        if (resolve_file(m, name, path, sizeof path) != 0) {
            fv_format(problem, size, "invalid parameter: thrust_curve_file = %s: the file's path is longer than %d bytes",
                        name_repr, TA_PATH_SIZE - 1);
            return -1;
        }
        if (fv_thrust_curve_read_file(path, &curve, reason, sizeof reason) != 0) {
            fv_format(problem, size, "invalid parameter: thrust_curve_file = %s: %s", name_repr, reason);
            return -1;
        }
        fv_thrust_curve_free(&m->curve);
        m->curve = curve;
        m->table_loaded = 1;
        fv_format(m->loaded_path, sizeof m->loaded_path, "%s", path);
        m->loaded_checksum = fv_thrust_curve_checksum(&curve);
        s->has_curve_file = 1;
        fv_format(s->curve_path, sizeof s->curve_path, "%s", path);
        s->curve_checksum = m->loaded_checksum;
    } else {
        use_vehicle_a(m);
        s->has_curve_file = 0;
        s->curve_path[0] = '\0';
        s->curve_checksum = fv_thrust_curve_checksum(&m->curve);
    }
    s->applied_scale = scale;
    s->applied_ignition_s = ignition;
    s->applied_offset_k = offset;
    return 0;
}

static fv_status ta_exit_initialization(void *instance)
{
    ta_instance *m = (ta_instance *)instance;
    ta_state *s = &m->s;
    s->has_problem = 0;
    s->problem[0] = '\0';
    if (apply_parameters(m, s->problem, sizeof s->problem) != 0) {
        s->has_problem = 1;
    }
    s->initialized = 1;
    refresh_outputs(m);
    if (s->has_problem) {
        return report(m, FV_ERROR, s->problem);
    }
    if (s->has_input_problem) {
        return report(m, FV_DISCARD, s->input_problem);
    }
    return FV_OK;
}

static fv_status ta_do_step(void *instance, double current_time, double step_size)
{
    ta_instance *m = (ta_instance *)instance;
    ta_state *s = &m->s;
    if (s->has_problem) {
        return report(m, FV_ERROR, s->problem);
    }
    if (!(isfinite(current_time) && isfinite(step_size) && step_size >= 0.0)) {
        char message[TA_MESSAGE_SIZE], t[FV_REPR_SIZE], h[FV_REPR_SIZE];
        fv_repr_double(current_time, t, sizeof t);
        fv_repr_double(step_size, h, sizeof h);
        fv_format(message, sizeof message,
                       "doStep(currentCommunicationPoint = %s s, communicationStepSize = %s s) rejected: a time "
                       "must be finite and a step >= 0",
                       t, h);
        return report(m, FV_ERROR, message);
    }
    if (s->has_input_problem) {
        return report(m, FV_DISCARD, s->input_problem);
    }
    s->time_s = current_time + step_size;
    refresh_outputs(m);
    return FV_OK;
}

static void *ta_state_block(void *instance)
{
    return &((ta_instance *)instance)->s;
}

static fv_status ta_state_restored(void *instance)
{
    ta_instance *m = (ta_instance *)instance;
    ta_state *s = &m->s;
    char reason[TA_MESSAGE_SIZE];
    /* the strings of a block from elsewhere may lack their NUL */
    s->thrust_curve_file[sizeof s->thrust_curve_file - 1] = '\0';
    s->curve_path[sizeof s->curve_path - 1] = '\0';
    s->problem[sizeof s->problem - 1] = '\0';
    s->input_problem[sizeof s->input_problem - 1] = '\0';
    if (s->has_curve_file) {
        if (!(m->table_loaded && strcmp(m->loaded_path, s->curve_path) == 0
              && m->loaded_checksum == s->curve_checksum)) {
            fv_thrust_curve curve;
            char name[512];
            fv_repr_string(s->curve_path, strlen(s->curve_path), name, sizeof name);
            if (fv_thrust_curve_read_file(s->curve_path, &curve, reason, sizeof reason) != 0) {
                fv_format(s->problem, sizeof s->problem,
                               "FMU state refused: its thrust curve file %s cannot be read again: %s", name, reason);
                s->has_problem = 1;
                refresh_outputs(m);
                return report(m, FV_ERROR, s->problem);
            }
            if (fv_thrust_curve_checksum(&curve) != s->curve_checksum) {
                fv_thrust_curve_free(&curve);
                fv_format(s->problem, sizeof s->problem,
                               "FMU state refused: its thrust curve file %s has changed since the state was saved",
                               name);
                s->has_problem = 1;
                refresh_outputs(m);
                return report(m, FV_ERROR, s->problem);
            }
            fv_thrust_curve_free(&m->curve);
            m->curve = curve;
            m->table_loaded = 1;
            fv_format(m->loaded_path, sizeof m->loaded_path, "%s", s->curve_path);
            m->loaded_checksum = s->curve_checksum;
        }
    } else if (m->table_loaded) {
        use_vehicle_a(m);
    }
    refresh_outputs(m);
    return FV_OK;
}

const fv_model_class fv_thrust_atmosphere_class = {
    "ThrustAtmosphere",
    "{547b337c-0a98-5095-9f19-43bee16fb5f5}",
    VARIABLES,
    N_VARIABLES,
    sizeof(ta_state),
    ta_instantiate,
    ta_free,
    ta_reset,
    ta_set_real,
    ta_get_real,
    ta_set_integer,
    ta_get_integer,
    ta_set_boolean,
    ta_get_boolean,
    ta_set_string,
    ta_get_string,
    ta_enter_initialization,
    ta_exit_initialization,
    ta_do_step,
    ta_state_block,
    ta_state_restored,
};
