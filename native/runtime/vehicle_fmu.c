/*
 * vehicle_fmu.c -- the FlexibleVehicle fv_model_class: the variables of the Python FMU
 * (fmu/flexiblevehicle_fmu.py: names, value references, types, causalities; pythonfmu numbers the
 * variables in registration order), its parameter checks and messages (build_vehicle_model,
 * fmu/fmi_guard.py GuardedSlave) and its doStep: the inputs held over [t, t + H] and
 * ceil(H / internal_step) equal RK4 steps (FlexibleVehicleModel.step; integrate.substep_count).
 *
 * Build-time parameters: vehicle_file, aero_model_file and n_elements are those of the exported data
 * (resources/vehicle.fvd); setting another value is FV_ERROR with a message. Every other parameter is
 * applied at exitInitializationMode. A NaN, infinite or impossible input makes doStep FV_DISCARD
 * naming the input and value; a state that turns non-finite makes doStep FV_DISCARD and leaves the
 * state at the start of the step.
 *
 * Every mutable value lives in one POD block (vehicle_pod). The assembled model and the output
 * cache are derived from it (state_restored re-derives them).
 */
#include "vehicle.h"

#include "pyrepr.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define STATE_FORMAT 0x46560204u /* "FV", vehicle, layout 4 (the misalignment parameters, load_station, the
                                     burn's parameters and the delivered impulse) */
#define N_REAL_PARAMETERS 15
#define N_INTEGER_PARAMETERS 3
#define N_BOOLEAN_PARAMETERS 3
#define N_REAL_INPUTS 9
#define VR_FIRST_INTEGER 15
#define VR_FIRST_BOOLEAN 18
#define VR_FIRST_STRING 21
#define VR_FIRST_INPUT 23
#define VR_MOTOR_ON 32
#define VR_FIRST_OUTPUT 33
#define VR_FIRST_MODAL (VR_FIRST_OUTPUT + FV_VEHICLE_N_OUTPUTS)
/* flight_path_angle, heading: appended after every earlier variable (SPEC section 13) */
#define VR_FIRST_PATH 103
/* thrust misalignment and CG offset parameters: appended after the outputs (fmu/flexiblevehicle_fmu.py
   MISALIGNMENT_PARAMETERS), the earlier value references unchanged */
#define VR_FIRST_MISALIGNMENT 105
#define N_MISALIGNMENT 4
#define N_VARIABLES 120
#define MAX_THRUST_MISALIGNMENT_RAD 0.2 /* flexvehicle.dynamics.MAX_THRUST_MISALIGNMENT_RAD */
/* load_station, then the internal loads at it: appended after them (SPEC section 12) */
#define VR_LOAD_STATION 109
#define VR_FIRST_LOAD 110
#define N_LOAD_OUTPUTS 6
#define LOAD_STATION_DEFAULT_M 5.0  /* the middle of vehicle A (fmu/flexiblevehicle_fmu.py) */
/* the propellant burn (SPEC section 12), appended after every earlier variable */
#define VR_VARIABLE_MASS 116
#define VR_TOTAL_IMPULSE 117
#define VR_MASS 118
#define VR_BURNED_FRACTION 119
#define TOTAL_IMPULSE_DEFAULT_NS (FV_VEHICLE_A_THRUST_N * FV_VEHICLE_A_BURN_TIME_S) /* vehicle A's motor */
#define MAX_SUBSTEPS 1000000.0
#define MIN_STEP_S 1.0e-6
#define MAX_THRUST_N 1e9            /* flexvehicle.limits.MAX_THRUST_N */
#define MIN_AIRSPEED_M_S 1e-6       /* below it doStep is refused (the air data divide by it) */

enum { P_BENDING_DAMPING, P_TORSION_DAMPING, P_STIFFNESS_SCALE, P_INTERNAL_STEP, P_ALTITUDE0, P_MACH0,
       P_FLIGHT_PATH_ANGLE0, P_HEADING0, P_ALPHA0, P_BETA0, P_ROLL0, P_P0, P_Q0, P_R0, P_IMU_STATION };
enum { I_N_BENDING, I_N_TORSION, I_N_ELEMENTS };
enum { B_ELASTIC, B_AXIAL_FORCE_FOLLOWER, B_GEOMETRIC_STIFFNESS };
enum { IN_THRUST, IN_AIR_DENSITY, IN_SPEED_OF_SOUND, IN_WIND_NORTH, IN_WIND_EAST, IN_WIND_DOWN, IN_FIN_PITCH,
       IN_FIN_YAW, IN_FIN_ROLL };

static const fv_variable variables[N_VARIABLES] = {
    {0, "bending_damping_ratio", FV_REAL, FV_PARAMETER},
    {1, "torsion_damping_ratio", FV_REAL, FV_PARAMETER},
    {2, "stiffness_scale", FV_REAL, FV_PARAMETER},
    {3, "internal_step", FV_REAL, FV_PARAMETER},
    {4, "altitude0", FV_REAL, FV_PARAMETER},
    {5, "mach0", FV_REAL, FV_PARAMETER},
    {6, "flight_path_angle0", FV_REAL, FV_PARAMETER},
    {7, "heading0", FV_REAL, FV_PARAMETER},
    {8, "alpha0", FV_REAL, FV_PARAMETER},
    {9, "beta0", FV_REAL, FV_PARAMETER},
    {10, "roll0", FV_REAL, FV_PARAMETER},
    {11, "p0", FV_REAL, FV_PARAMETER},
    {12, "q0", FV_REAL, FV_PARAMETER},
    {13, "r0", FV_REAL, FV_PARAMETER},
    {14, "imu_station", FV_REAL, FV_PARAMETER},
    {15, "n_bending_modes", FV_INTEGER, FV_PARAMETER},
    {16, "n_torsion_modes", FV_INTEGER, FV_PARAMETER},
    {17, "n_elements", FV_INTEGER, FV_PARAMETER},
    {18, "elastic", FV_BOOLEAN, FV_PARAMETER},
    {19, "axial_force_follower", FV_BOOLEAN, FV_PARAMETER},
    {20, "geometric_stiffness", FV_BOOLEAN, FV_PARAMETER},
    {21, "vehicle_file", FV_STRING, FV_PARAMETER},
    {22, "aero_model_file", FV_STRING, FV_PARAMETER},
    {23, "thrust", FV_REAL, FV_INPUT},
    {24, "air_density", FV_REAL, FV_INPUT},
    {25, "speed_of_sound", FV_REAL, FV_INPUT},
    {26, "wind_north", FV_REAL, FV_INPUT},
    {27, "wind_east", FV_REAL, FV_INPUT},
    {28, "wind_down", FV_REAL, FV_INPUT},
    {29, "fin_pitch", FV_REAL, FV_INPUT},
    {30, "fin_yaw", FV_REAL, FV_INPUT},
    {31, "fin_roll", FV_REAL, FV_INPUT},
    {32, "motor_on", FV_BOOLEAN, FV_INPUT},
    {33, "north", FV_REAL, FV_OUTPUT},
    {34, "east", FV_REAL, FV_OUTPUT},
    {35, "altitude", FV_REAL, FV_OUTPUT},
    {36, "v_north", FV_REAL, FV_OUTPUT},
    {37, "v_east", FV_REAL, FV_OUTPUT},
    {38, "v_down", FV_REAL, FV_OUTPUT},
    {39, "u", FV_REAL, FV_OUTPUT},
    {40, "v", FV_REAL, FV_OUTPUT},
    {41, "w", FV_REAL, FV_OUTPUT},
    {42, "p", FV_REAL, FV_OUTPUT},
    {43, "q", FV_REAL, FV_OUTPUT},
    {44, "r", FV_REAL, FV_OUTPUT},
    {45, "quat_a", FV_REAL, FV_OUTPUT},
    {46, "quat_b", FV_REAL, FV_OUTPUT},
    {47, "quat_c", FV_REAL, FV_OUTPUT},
    {48, "quat_d", FV_REAL, FV_OUTPUT},
    {49, "roll", FV_REAL, FV_OUTPUT},
    {50, "pitch", FV_REAL, FV_OUTPUT},
    {51, "yaw", FV_REAL, FV_OUTPUT},
    {52, "alpha", FV_REAL, FV_OUTPUT},
    {53, "beta", FV_REAL, FV_OUTPUT},
    {54, "mach", FV_REAL, FV_OUTPUT},
    {55, "dynamic_pressure", FV_REAL, FV_OUTPUT},
    {56, "airspeed", FV_REAL, FV_OUTPUT},
    {57, "nose_deflection_y", FV_REAL, FV_OUTPUT},
    {58, "nose_deflection_z", FV_REAL, FV_OUTPUT},
    {59, "nose_twist", FV_REAL, FV_OUTPUT},
    {60, "static_margin", FV_REAL, FV_OUTPUT},
    {61, "aero_force_x", FV_REAL, FV_OUTPUT},
    {62, "aero_force_y", FV_REAL, FV_OUTPUT},
    {63, "aero_force_z", FV_REAL, FV_OUTPUT},
    {64, "aero_moment_x", FV_REAL, FV_OUTPUT},
    {65, "aero_moment_y", FV_REAL, FV_OUTPUT},
    {66, "aero_moment_z", FV_REAL, FV_OUTPUT},
    {67, "imu_p", FV_REAL, FV_OUTPUT},
    {68, "imu_q", FV_REAL, FV_OUTPUT},
    {69, "imu_r", FV_REAL, FV_OUTPUT},
    {70, "imu_ax", FV_REAL, FV_OUTPUT},
    {71, "imu_ay", FV_REAL, FV_OUTPUT},
    {72, "imu_az", FV_REAL, FV_OUTPUT},
    {73, "zeta_1", FV_REAL, FV_OUTPUT},
    {74, "zeta_2", FV_REAL, FV_OUTPUT},
    {75, "zeta_3", FV_REAL, FV_OUTPUT},
    {76, "zeta_4", FV_REAL, FV_OUTPUT},
    {77, "zeta_5", FV_REAL, FV_OUTPUT},
    {78, "zeta_6", FV_REAL, FV_OUTPUT},
    {79, "zeta_dot_1", FV_REAL, FV_OUTPUT},
    {80, "zeta_dot_2", FV_REAL, FV_OUTPUT},
    {81, "zeta_dot_3", FV_REAL, FV_OUTPUT},
    {82, "zeta_dot_4", FV_REAL, FV_OUTPUT},
    {83, "zeta_dot_5", FV_REAL, FV_OUTPUT},
    {84, "zeta_dot_6", FV_REAL, FV_OUTPUT},
    {85, "eta_1", FV_REAL, FV_OUTPUT},
    {86, "eta_2", FV_REAL, FV_OUTPUT},
    {87, "eta_3", FV_REAL, FV_OUTPUT},
    {88, "eta_4", FV_REAL, FV_OUTPUT},
    {89, "eta_5", FV_REAL, FV_OUTPUT},
    {90, "eta_6", FV_REAL, FV_OUTPUT},
    {91, "eta_dot_1", FV_REAL, FV_OUTPUT},
    {92, "eta_dot_2", FV_REAL, FV_OUTPUT},
    {93, "eta_dot_3", FV_REAL, FV_OUTPUT},
    {94, "eta_dot_4", FV_REAL, FV_OUTPUT},
    {95, "eta_dot_5", FV_REAL, FV_OUTPUT},
    {96, "eta_dot_6", FV_REAL, FV_OUTPUT},
    {97, "gamma_1", FV_REAL, FV_OUTPUT},
    {98, "gamma_2", FV_REAL, FV_OUTPUT},
    {99, "gamma_3", FV_REAL, FV_OUTPUT},
    {100, "gamma_dot_1", FV_REAL, FV_OUTPUT},
    {101, "gamma_dot_2", FV_REAL, FV_OUTPUT},
    {102, "gamma_dot_3", FV_REAL, FV_OUTPUT},
    {103, "flight_path_angle", FV_REAL, FV_OUTPUT},
    {104, "heading", FV_REAL, FV_OUTPUT},
    {105, "thrust_misalignment_pitch", FV_REAL, FV_PARAMETER},
    {106, "thrust_misalignment_yaw", FV_REAL, FV_PARAMETER},
    {107, "cg_offset_y", FV_REAL, FV_PARAMETER},
    {108, "cg_offset_z", FV_REAL, FV_PARAMETER},
    {109, "load_station", FV_REAL, FV_PARAMETER},
    {110, "shear_y", FV_REAL, FV_OUTPUT},
    {111, "shear_z", FV_REAL, FV_OUTPUT},
    {112, "bending_moment_y", FV_REAL, FV_OUTPUT},
    {113, "bending_moment_z", FV_REAL, FV_OUTPUT},
    {114, "torque", FV_REAL, FV_OUTPUT},
    {115, "axial_force", FV_REAL, FV_OUTPUT},
    {116, "variable_mass", FV_BOOLEAN, FV_PARAMETER},
    {117, "total_impulse", FV_REAL, FV_PARAMETER},
    {118, "mass", FV_REAL, FV_OUTPUT},
    {119, "burned_fraction", FV_REAL, FV_OUTPUT},
};
/* the component of fv_vehicle_loads (force_x, shear_y, shear_z, torque, bending_y, bending_z) of
   each load output, in the table's order */
static const int load_component[N_LOAD_OUTPUTS] = {1, 2, 4, 5, 3, 0};

/* The parameters a model and its initial state are built from (FlexibleVehicle._parameters). */
typedef struct {
    double reals[N_REAL_PARAMETERS];
    int integers[N_INTEGER_PARAMETERS];
    int booleans[N_BOOLEAN_PARAMETERS];
    double misalignment[N_MISALIGNMENT]; /* pitch, yaw [rad], cg offset y, z [m] */
    double load_station;  /* VR_LOAD_STATION (fixed) */
    int variable_mass;     /* the burn (vehicle_mass.c) */
    int unused;            /* no padding: the struct is compared with memcmp */
    double total_impulse;  /* N s */
} vehicle_parameters;

typedef struct {
    unsigned int format;
    int phase;            /* 0 instantiated, 1 initialization mode, 2 initialized */
    int problem;          /* an invalid parameter was found at exitInitializationMode */
    int has_model;        /* state[] is the state of model_parameters */
    int n_state;
    int motor_on;
    double time;
    vehicle_parameters parameters;
    vehicle_parameters model_parameters;
    double inputs[N_REAL_INPUTS];
    double state[FV_VEHICLE_MAX_STATE];
    double impulse;       /* N s delivered since the start: integrated with the state (variable mass) */
    char problem_message[1024];
    char strings[2][FV_MAX_STRING];
} vehicle_pod;

typedef struct {
    vehicle_pod pod;
    fv_vehicle_data *data;
    fv_log_sink sink;
    int assembled;                       /* model holds assembled_for */
    vehicle_parameters assembled_for;
    int outputs_valid;
    double outputs[FV_VEHICLE_N_OUTPUTS + FV_VEHICLE_N_VM_OUTPUTS];
    double loads[FV_VEHICLE_N_LOADS];    /* at load_station, valid with outputs_valid */
    int has_load_station;                /* load_station_integrals hold the assembled load_station */
    fv_vehicle_load_station load_station_integrals;
    fv_vehicle_model model;
    fv_vehicle_vm *vm;                   /* variable mass: the quasi-steady models (for assembled_for) */
    fv_vehicle_load_station *vm_load_stations; /* variable mass: load_station's integrals per fraction */
} vehicle_instance;

static const char *const real_parameter_names[N_REAL_PARAMETERS] = {
    "bending_damping_ratio", "torsion_damping_ratio", "stiffness_scale", "internal_step", "altitude0", "mach0",
    "flight_path_angle0", "heading0", "alpha0", "beta0", "roll0", "p0", "q0", "r0", "imu_station"};
static const char *const misalignment_names[N_MISALIGNMENT] = {
    "thrust_misalignment_pitch", "thrust_misalignment_yaw", "cg_offset_y", "cg_offset_z"};
static const char *const input_names[FV_VEHICLE_N_INPUTS] = {
    "thrust", "motor_on", "air_density", "speed_of_sound", "wind_north", "wind_east", "wind_down",
    "fin_pitch", "fin_yaw", "fin_roll"};

static const char *name_of(unsigned int vr)
{
    return vr < N_VARIABLES ? variables[vr].name : "(unknown)";
}

/* ------------------------------------------------------------------ defaults (the Python FMU's starts) */
static void set_defaults(vehicle_instance *inst)
{
    vehicle_pod *s = &inst->pod;
    const double deg = 3.141592653589793 / 180.0;
    double density = 0.0, speed_of_sound = 0.0;
    char text[64];
    memset(s, 0, sizeof *s);
    s->format = STATE_FORMAT;
    s->parameters.reals[P_BENDING_DAMPING] = 0.02;
    s->parameters.reals[P_TORSION_DAMPING] = 0.02;
    s->parameters.reals[P_STIFFNESS_SCALE] = 1.0;
    s->parameters.reals[P_INTERNAL_STEP] = 2.5e-4;
    s->parameters.reals[P_ALTITUDE0] = 1000.0;
    s->parameters.reals[P_MACH0] = 3.0;
    s->parameters.reals[P_ALPHA0] = 1.0 * deg;
    s->parameters.reals[P_BETA0] = 0.5 * deg;
    s->parameters.reals[P_IMU_STATION] = 2.5;
    s->parameters.load_station = LOAD_STATION_DEFAULT_M;
    s->parameters.variable_mass = 0;
    s->parameters.total_impulse = TOTAL_IMPULSE_DEFAULT_NS;
    s->parameters.integers[I_N_BENDING] = 3;
    s->parameters.integers[I_N_TORSION] = 1;
    s->parameters.integers[I_N_ELEMENTS] = inst->data->n_elements;
    s->parameters.booleans[B_ELASTIC] = 1;
    s->parameters.booleans[B_AXIAL_FORCE_FOLLOWER] = 1;
    s->parameters.booleans[B_GEOMETRIC_STIFFNESS] = 1;
    /* the default air data: US 1976 at the default altitude0, rounded to 16 significant digits as
       the Python FMU writes them into modelDescription.xml */
    (void)fv_vehicle_us1976(1000.0, 0.0, &density, &speed_of_sound);
    (void)snprintf(text, sizeof text, "%.16g", density);
    s->inputs[IN_AIR_DENSITY] = strtod(text, NULL);
    (void)snprintf(text, sizeof text, "%.16g", speed_of_sound);
    s->inputs[IN_SPEED_OF_SOUND] = strtod(text, NULL);
    (void)snprintf(s->strings[0], FV_MAX_STRING, "%s", inst->data->vehicle_file);
    (void)snprintf(s->strings[1], FV_MAX_STRING, "%s", inst->data->aero_model_file);
    inst->assembled = 0;
    inst->outputs_valid = 0;
}

/* ------------------------------------------------------------------ parameter checks (build_vehicle_model) */
static void repr(char *buffer, size_t size, double value)
{
    fv_vehicle_repr(buffer, size, value);
}

static fv_vehicle_options options_of(const vehicle_parameters *p)
{
    fv_vehicle_options options;
    options.n = p->booleans[B_ELASTIC] ? p->integers[I_N_BENDING] : 0;
    options.nt = p->booleans[B_ELASTIC] ? p->integers[I_N_TORSION] : 0;
    options.bending_damping = p->reals[P_BENDING_DAMPING];
    options.torsion_damping = p->reals[P_TORSION_DAMPING];
    options.stiffness_scale = p->reals[P_STIFFNESS_SCALE];
    options.imu_station = p->reals[P_IMU_STATION];
    options.axial_force_follower = p->booleans[B_AXIAL_FORCE_FOLLOWER];
    options.geometric_stiffness = p->booleans[B_GEOMETRIC_STIFFNESS];
    options.thrust_misalignment_pitch = p->misalignment[0];
    options.thrust_misalignment_yaw = p->misalignment[1];
    options.cg_offset_y = p->misalignment[2];
    options.cg_offset_z = p->misalignment[3];
    return options;
}

/* 0 when valid, else -1 with the Python FMU's message (without "invalid parameter: ") */
static int check_parameters(const vehicle_instance *inst, const vehicle_parameters *p, char *message, size_t size,
                            double *speed_of_sound)
{
    char a[64];
    int k;
    double value, density;
    for (k = 0; k < N_REAL_PARAMETERS; ++k) {
        if (!isfinite(p->reals[k])) {
            repr(a, sizeof a, p->reals[k]);
            (void)snprintf(message, size, "%s = %s must be a finite number", real_parameter_names[k], a);
            return -1;
        }
    }
    for (k = 0; k < N_MISALIGNMENT; ++k) {
        if (!isfinite(p->misalignment[k])) {
            repr(a, sizeof a, p->misalignment[k]);
            (void)snprintf(message, size, "%s = %s must be a finite number", misalignment_names[k], a);
            return -1;
        }
    }
    if (!(isfinite(p->total_impulse) && p->total_impulse > 0.0)) {
        repr(a, sizeof a, p->total_impulse);
        (void)snprintf(message, size, "total_impulse = %s N.s must be > 0 (and finite): the motor's total impulse", a);
        return -1;
    }
    value = p->reals[P_INTERNAL_STEP];
    if (!(value >= MIN_STEP_S)) {
        repr(a, sizeof a, value);
        (void)snprintf(message, size, "internal_step = %s s must be at least 1e-06 s (and finite)", a);
        return -1;
    }
    value = p->reals[P_MACH0];
    if (!(value >= 0.01 && value <= 30.0)) {
        repr(a, sizeof a, value);
        (void)snprintf(message, size, "mach0 = %s must be within [0.01, 30]", a);
        return -1;
    }
    if (p->integers[I_N_BENDING] < 0 || p->integers[I_N_BENDING] > FV_VEHICLE_MAX_BENDING) {
        (void)snprintf(message, size, "n_bending_modes = %d must be within 0..%d", p->integers[I_N_BENDING],
                       FV_VEHICLE_MAX_BENDING);
        return -1;
    }
    if (p->integers[I_N_TORSION] < 0 || p->integers[I_N_TORSION] > FV_VEHICLE_MAX_TORSION) {
        (void)snprintf(message, size, "n_torsion_modes = %d must be within 0..%d", p->integers[I_N_TORSION],
                       FV_VEHICLE_MAX_TORSION);
        return -1;
    }
    if (p->integers[I_N_BENDING] > inst->data->nb || p->integers[I_N_TORSION] > inst->data->nt) {
        (void)snprintf(message, size, "n_bending_modes = %d, n_torsion_modes = %d: this FMU was built with %d + %d modes",
                       p->integers[I_N_BENDING], p->integers[I_N_TORSION], inst->data->nb, inst->data->nt);
        return -1;
    }
    for (k = P_BENDING_DAMPING; k <= P_TORSION_DAMPING; ++k) { /* ModelOptions.validated */
        value = p->reals[k];
        if (!(value >= 0.0 && value < 1.0)) {
            repr(a, sizeof a, value);
            (void)snprintf(message, size, "%s = %s must be within [0, 1)", real_parameter_names[k], a);
            return -1;
        }
    }
    value = p->reals[P_STIFFNESS_SCALE];
    repr(a, sizeof a, value);
    if (!(value > 0.0)) {
        (void)snprintf(message, size, "stiffness_scale = %s must be > 0", a);
        return -1;
    }
    if (!(value >= 1.0e-6 && value <= 1.0e6)) {
        (void)snprintf(message, size, "stiffness_scale = %s must be within [1e-06, 1e+06]", a);
        return -1;
    }
    if (p->variable_mass && inst->data->vm_n < 2) { /* after the vehicle is read, as the Python FMU */
        (void)snprintf(message, size, "variable_mass = True: vehicle_file = '%.200s' has no propellant block "
                       "(docs/manual/loads-and-propellant.md)", inst->data->vehicle_file);
        return -1;
    }
    value = p->reals[P_IMU_STATION];
    if (!(value >= 0.0 && value <= inst->data->length)) {
        char length[FV_REPR_SIZE];
        repr(a, sizeof a, value);
        fv_format_g(inst->data->length, length, sizeof length);
        (void)snprintf(message, size, "imu_station = %s m must be within [0, %s] m (the body)", a, length);
        return -1;
    }
    for (k = 0; k < N_MISALIGNMENT; ++k) { /* build_vehicle_model: MISALIGNMENT_PARAMETERS */
        value = p->misalignment[k];
        repr(a, sizeof a, value);
        if (k < 2 && !(fabs(value) <= MAX_THRUST_MISALIGNMENT_RAD)) {
            (void)snprintf(message, size, "%s = %s rad must be within [-0.2, 0.2] rad (a misalignment, not thrust "
                           "vectoring)", misalignment_names[k], a);
            return -1;
        }
        if (k >= 2 && !(fabs(value) <= 0.5 * inst->data->diameter)) {
            char radius[FV_REPR_SIZE];
            fv_format_g(0.5 * inst->data->diameter, radius, sizeof radius);
            (void)snprintf(message, size, "%s = %s m lies outside the body (radius %s m)", misalignment_names[k], a,
                           radius);
            return -1;
        }
    }
    value = p->load_station;
    if (!isfinite(value)) {
        repr(a, sizeof a, value);
        (void)snprintf(message, size, "load_station = %s must be a finite number", a);
        return -1;
    }
    if (!(value >= 0.0 && value <= inst->data->length)) {
        char length[FV_REPR_SIZE];
        repr(a, sizeof a, value);
        fv_format_g(inst->data->length, length, sizeof length);
        (void)snprintf(message, size, "load_station = %s m must be within [0, %s] m (the body)", a, length);
        return -1;
    }
    value = p->reals[P_ALTITUDE0];
    if (fv_vehicle_us1976(value, 0.0, &density, speed_of_sound) != 0) {
        repr(a, sizeof a, value);
        (void)snprintf(message, size,
                       "altitude0 = %s m: altitude_m = %s m is outside the U.S. Standard Atmosphere 1976 range "
                       "[0, 86000] m", a, a);
        return -1;
    }
    return 0;
}

/* The assembled model for the model parameters (re-derived after a restore); 0 or -1. */
static int assemble(vehicle_instance *inst, const vehicle_parameters *p, char *message, size_t size)
{
    fv_vehicle_options options;
    if (inst->assembled && memcmp(&inst->assembled_for, p, sizeof *p) == 0) {
        return 0;
    }
    options = options_of(p);
    inst->assembled = 0;
    fv_vehicle_vm_free(inst->vm);
    inst->vm = NULL;
    free(inst->vm_load_stations);
    inst->vm_load_stations = NULL;
    inst->has_load_station = 0;
    if (fv_vehicle_model_setup(&inst->model, inst->data, &options, message, size) != 0) {
        return -1;
    }
    if (p->variable_mass) {
        inst->vm = fv_vehicle_vm_create(inst->data, 0, &options, p->total_impulse, message, size);
        if (inst->vm == NULL) {
            return -1;
        }
        /* the internal loads' integrals at load_station for every fraction's model (a data file
           without the per-fraction mass distribution: the load outputs read NaN) */
        inst->vm_load_stations = (fv_vehicle_load_station *)malloc(fv_vehicle_vm_load_stations_size(inst->vm, 1));
        inst->has_load_station = inst->vm_load_stations != NULL &&
            fv_vehicle_vm_load_stations_setup(inst->vm, &p->load_station, 1, inst->vm_load_stations, message,
                                              size) == 0;
    } else {
        /* the internal loads' integrals at load_station (a data file without the load records:
           the load outputs read NaN) */
        inst->has_load_station = fv_vehicle_load_station_setup(&inst->model, p->load_station,
                                                               &inst->load_station_integrals, message, size) == 0;
    }
    message[0] = '\0';
    inst->assembled_for = *p;
    inst->assembled = 1;
    return 0;
}

/* FlexibleVehicle._ensure_model: model and initial state of the current parameters. */
static fv_status ensure_model(vehicle_instance *inst, char *message, size_t size)
{
    vehicle_pod *s = &inst->pod;
    double speed_of_sound = 0.0;
    fv_vehicle_conditions ic;
    const double *r = s->parameters.reals;
    if (s->has_model && memcmp(&s->model_parameters, &s->parameters, sizeof s->parameters) == 0) {
        return assemble(inst, &s->model_parameters, message, size) == 0 ? FV_OK : FV_ERROR;
    }
    if (check_parameters(inst, &s->parameters, message, size, &speed_of_sound) != 0) {
        return FV_ERROR;
    }
    if (assemble(inst, &s->parameters, message, size) != 0) {
        return FV_ERROR;
    }
    ic.altitude = r[P_ALTITUDE0];
    ic.mach = r[P_MACH0];
    ic.flight_path_angle = r[P_FLIGHT_PATH_ANGLE0];
    ic.heading = r[P_HEADING0];
    ic.alpha = r[P_ALPHA0];
    ic.beta = r[P_BETA0];
    ic.roll = r[P_ROLL0];
    ic.p = r[P_P0];
    ic.q = r[P_Q0];
    ic.r = r[P_R0];
    ic.north = 0.0;
    ic.east = 0.0;
    memset(s->state, 0, sizeof s->state);
    fv_vehicle_initial_state(&inst->model, &ic, speed_of_sound, s->state);
    s->n_state = inst->model.size;
    s->impulse = 0.0;
    s->model_parameters = s->parameters;
    s->has_model = 1;
    inst->outputs_valid = 0;
    return FV_OK;
}

/* ------------------------------------------------------------------ class functions */
static void *vehicle_instantiate(const char *resource_dir, const fv_log_sink *sink)
{
    char error[1024];
    vehicle_instance *inst;
    fv_vehicle_data *data = fv_vehicle_data_read(resource_dir, error, sizeof error);
    if (data == NULL) {
        fv_log(sink, FV_ERROR, FV_LOG_ERROR, "FlexibleVehicle: %s", error);
        return NULL;
    }
    inst = (vehicle_instance *)calloc(1, sizeof *inst);
    if (inst == NULL) {
        fv_vehicle_data_free(data);
        fv_log(sink, FV_ERROR, FV_LOG_ERROR, "FlexibleVehicle: out of memory");
        return NULL;
    }
    inst->data = data;
    if (sink != NULL) {
        inst->sink = *sink;
    }
    set_defaults(inst);
    return inst;
}

static void vehicle_free(void *instance)
{
    vehicle_instance *inst = (vehicle_instance *)instance;
    if (inst != NULL) {
        fv_vehicle_vm_free(inst->vm);
        free(inst->vm_load_stations);
        fv_vehicle_data_free(inst->data);
        free(inst);
    }
}

static fv_status vehicle_reset(void *instance)
{
    set_defaults((vehicle_instance *)instance);
    return FV_OK;
}

static fv_status fixed_after_initialization(vehicle_instance *inst, unsigned int vr, const char *value_text)
{
    fv_log(&inst->sink, FV_WARNING, FV_LOG_WARNING,
           "%s = %s ignored: %s is a fixed parameter and cannot change after initialization", name_of(vr), value_text,
           name_of(vr));
    return FV_WARNING;
}

static fv_status wrong_variable(vehicle_instance *inst, unsigned int vr, const char *what)
{
    fv_log(&inst->sink, FV_ERROR, FV_LOG_ERROR, "%s of value reference %u (%s) refused: not a variable of that kind",
           what, vr, name_of(vr));
    return FV_ERROR;
}

static fv_status vehicle_set_real(void *instance, unsigned int vr, double value)
{
    vehicle_instance *inst = (vehicle_instance *)instance;
    if (vr < N_REAL_PARAMETERS) {
        if (inst->pod.phase == 2) {
            char text[64];
            repr(text, sizeof text, value);
            return fixed_after_initialization(inst, vr, text);
        }
        inst->pod.parameters.reals[vr] = value;
    } else if (vr >= VR_FIRST_MISALIGNMENT && vr < VR_FIRST_MISALIGNMENT + N_MISALIGNMENT) {
        if (inst->pod.phase == 2) {
            char text[64];
            repr(text, sizeof text, value);
            return fixed_after_initialization(inst, vr, text);
        }
        inst->pod.parameters.misalignment[vr - VR_FIRST_MISALIGNMENT] = value;
    } else if (vr == VR_LOAD_STATION) {
        if (inst->pod.phase == 2) {
            char text[64];
            repr(text, sizeof text, value);
            return fixed_after_initialization(inst, vr, text);
        }
        inst->pod.parameters.load_station = value;
    } else if (vr == VR_TOTAL_IMPULSE) {
        if (inst->pod.phase == 2) {
            char text[64];
            repr(text, sizeof text, value);
            return fixed_after_initialization(inst, vr, text);
        }
        inst->pod.parameters.total_impulse = value;
    } else if (vr >= VR_FIRST_INPUT && vr < VR_FIRST_INPUT + N_REAL_INPUTS) {
        inst->pod.inputs[vr - VR_FIRST_INPUT] = value;
    } else {
        return wrong_variable(inst, vr, "set real");
    }
    inst->outputs_valid = 0;
    return FV_OK;
}

static fv_status vehicle_set_integer(void *instance, unsigned int vr, int value)
{
    vehicle_instance *inst = (vehicle_instance *)instance;
    if (vr < VR_FIRST_INTEGER || vr >= VR_FIRST_BOOLEAN) {
        return wrong_variable(inst, vr, "set integer");
    }
    if (inst->pod.phase == 2) {
        char text[32];
        (void)snprintf(text, sizeof text, "%d", value);
        return fixed_after_initialization(inst, vr, text);
    }
    if (vr - VR_FIRST_INTEGER == I_N_ELEMENTS && value != inst->data->n_elements) {
        fv_log(&inst->sink, FV_ERROR, FV_LOG_ERROR,
               "n_elements = %d refused: this standalone FMU was built with n_elements = %d (the modal analysis is "
               "done at build time: python build.py builds another)", value, inst->data->n_elements);
        return FV_ERROR;
    }
    inst->pod.parameters.integers[vr - VR_FIRST_INTEGER] = value;
    inst->outputs_valid = 0;
    return FV_OK;
}

static fv_status vehicle_set_boolean(void *instance, unsigned int vr, int value)
{
    vehicle_instance *inst = (vehicle_instance *)instance;
    if (vr == VR_MOTOR_ON) {
        inst->pod.motor_on = value ? 1 : 0;
    } else if (vr >= VR_FIRST_BOOLEAN && vr < VR_FIRST_STRING) {
        if (inst->pod.phase == 2) {
            return fixed_after_initialization(inst, vr, value ? "True" : "False");
        }
        inst->pod.parameters.booleans[vr - VR_FIRST_BOOLEAN] = value ? 1 : 0;
    } else if (vr == VR_VARIABLE_MASS) {
        if (inst->pod.phase == 2) {
            return fixed_after_initialization(inst, vr, value ? "True" : "False");
        }
        inst->pod.parameters.variable_mass = value ? 1 : 0;
    } else {
        return wrong_variable(inst, vr, "set boolean");
    }
    inst->outputs_valid = 0;
    return FV_OK;
}

/* the value without leading and trailing white space (Python str.strip) equals the built one */
static int same_file(const char *value, const char *built)
{
    size_t start = 0, end = strlen(value), built_length = strlen(built);
    while (start < end && (value[start] == ' ' || (value[start] >= '\t' && value[start] <= '\r'))) start++;
    while (end > start && (value[end - 1] == ' ' || (value[end - 1] >= '\t' && value[end - 1] <= '\r'))) end--;
    return end - start == built_length && memcmp(value + start, built, built_length) == 0;
}

static fv_status vehicle_set_string(void *instance, unsigned int vr, const char *value)
{
    vehicle_instance *inst = (vehicle_instance *)instance;
    const char *built;
    size_t length;
    if (vr < VR_FIRST_STRING || vr >= VR_FIRST_INPUT) {
        return wrong_variable(inst, vr, "set string");
    }
    if (value == NULL) {
        value = "";
    }
    length = strlen(value);
    if (inst->pod.phase == 2) {
        return fixed_after_initialization(inst, vr, "(a string)");
    }
    built = vr == VR_FIRST_STRING ? inst->data->vehicle_file : inst->data->aero_model_file;
    if (length >= FV_MAX_STRING || !same_file(value, built)) {
        fv_log(&inst->sink, FV_ERROR, FV_LOG_ERROR,
               "%s = '%.200s' refused: this standalone FMU was built for %s = '%.200s' (the modal analysis and the "
               "exported data are made at build time: python build.py --vehicle FILE --aero FILE builds another)",
               name_of(vr), value, name_of(vr), built);
        return FV_ERROR;
    }
    memcpy(inst->pod.strings[vr - VR_FIRST_STRING], value, length + 1);
    return FV_OK;
}

static fv_vehicle_inputs current_inputs(const vehicle_pod *s)
{
    fv_vehicle_inputs in;
    in.thrust = s->inputs[IN_THRUST];
    in.motor_on = s->motor_on;
    in.air_density = s->inputs[IN_AIR_DENSITY];
    in.speed_of_sound = s->inputs[IN_SPEED_OF_SOUND];
    in.wind_north = s->inputs[IN_WIND_NORTH];
    in.wind_east = s->inputs[IN_WIND_EAST];
    in.wind_down = s->inputs[IN_WIND_DOWN];
    in.fin_pitch = s->inputs[IN_FIN_PITCH];
    in.fin_yaw = s->inputs[IN_FIN_YAW];
    in.fin_roll = s->inputs[IN_FIN_ROLL];
    return in;
}

/* dynamics.check_inputs with the FMU's names; 0 or -1 with the message */
static int check_inputs(const fv_vehicle_inputs *in, char *message, size_t size)
{
    const double values[FV_VEHICLE_N_INPUTS] = {in->thrust, 0.0, in->air_density, in->speed_of_sound, in->wind_north,
                                                in->wind_east, in->wind_down, in->fin_pitch, in->fin_yaw, in->fin_roll};
    char a[64];
    int k;
    for (k = 0; k < FV_VEHICLE_N_INPUTS; ++k) {
        if (k != 1 && !isfinite(values[k])) {
            repr(a, sizeof a, values[k]);
            (void)snprintf(message, size, "input %s = %s is not finite", input_names[k], a);
            return -1;
        }
    }
    if (!(in->thrust >= 0.0 && in->thrust <= MAX_THRUST_N)) { /* a motor file refuses negative thrust too */
        fv_format_g(in->thrust, a, sizeof a);
        (void)snprintf(message, size, "input thrust = %s N must be within [0, 1e+09] N", a);
        return -1;
    }
    if (!(in->air_density > 0.0)) {
        repr(a, sizeof a, in->air_density);
        (void)snprintf(message, size, "input air_density = %s must be > 0", a);
        return -1;
    }
    if (!(in->speed_of_sound > 0.0)) {
        repr(a, sizeof a, in->speed_of_sound);
        (void)snprintf(message, size, "input speed_of_sound = %s must be > 0", a);
        return -1;
    }
    return 0;
}

static void compute_outputs(vehicle_instance *inst)
{
    fv_vehicle_inputs in = current_inputs(&inst->pod);
    char message[256];
    if (inst->outputs_valid) {
        return;
    }
    if (check_inputs(&in, message, sizeof message) != 0) { /* the air-data outputs read NaN */
        in.air_density = NAN;
        in.speed_of_sound = NAN;
    }
    if (inst->vm != NULL) { /* the quasi-steady model at the burned fraction, and the burn's outputs */
        fv_vehicle_vm_outputs(inst->vm, inst->pod.state, &in, fv_vehicle_vm_fraction(inst->vm, inst->pod.impulse),
                              inst->outputs);
    } else {
        fv_vehicle_outputs(&inst->model, inst->pod.state, &in, inst->outputs);
        inst->outputs[FV_VEHICLE_N_OUTPUTS] = 0.0;
        inst->outputs[FV_VEHICLE_N_OUTPUTS + 1] = inst->data->mass;
    }
    if (inst->has_load_station && inst->vm != NULL) { /* the burn: the fractions' loads blended */
        fv_vehicle_vm_loads(inst->vm, inst->vm_load_stations, 1, inst->pod.state, &in,
                            fv_vehicle_vm_fraction(inst->vm, inst->pod.impulse), inst->loads);
    } else if (inst->has_load_station) {
        fv_vehicle_loads(&inst->model, &inst->load_station_integrals, 1, inst->pod.state, &in, inst->loads);
    } else {
        int k;
        for (k = 0; k < FV_VEHICLE_N_LOADS; ++k) inst->loads[k] = NAN;
    }
    inst->outputs_valid = 1;
}

static fv_status vehicle_get_real(void *instance, unsigned int vr, double *value)
{
    vehicle_instance *inst = (vehicle_instance *)instance;
    vehicle_pod *s = &inst->pod;
    if (vr < N_REAL_PARAMETERS) {
        *value = s->parameters.reals[vr];
        return FV_OK;
    }
    if (vr >= VR_FIRST_MISALIGNMENT && vr < VR_FIRST_MISALIGNMENT + N_MISALIGNMENT) {
        *value = s->parameters.misalignment[vr - VR_FIRST_MISALIGNMENT];
        return FV_OK;
    }
    if (vr >= VR_FIRST_INPUT && vr < VR_FIRST_INPUT + N_REAL_INPUTS) {
        *value = s->inputs[vr - VR_FIRST_INPUT];
        return FV_OK;
    }
    if (vr == VR_LOAD_STATION) {
        *value = s->parameters.load_station;
        return FV_OK;
    }
    if (vr == VR_TOTAL_IMPULSE) {
        *value = s->parameters.total_impulse;
        return FV_OK;
    }
    if (vr < VR_FIRST_OUTPUT || vr >= N_VARIABLES || vr == VR_VARIABLE_MASS) {
        return wrong_variable(inst, vr, "get real");
    }
    if (s->problem) {
        *value = NAN;
        return FV_OK;
    }
    if (s->phase < 2) { /* the outputs of the parameters set so far */
        char message[1024];
        if (ensure_model(inst, message, sizeof message) != FV_OK) {
            fv_log(&inst->sink, FV_ERROR, FV_LOG_ERROR, "invalid parameter: %s", message);
            *value = NAN;
            return FV_OK;
        }
    } else if (!s->has_model) {
        *value = NAN;
        return FV_OK;
    }
    if (vr >= VR_FIRST_LOAD && vr < VR_FIRST_LOAD + N_LOAD_OUTPUTS) { /* the internal loads at load_station */
        compute_outputs(inst);
        *value = inst->loads[load_component[vr - VR_FIRST_LOAD]];
        return FV_OK;
    }
    if (vr == VR_MASS || vr == VR_BURNED_FRACTION) {
        compute_outputs(inst);
        *value = inst->outputs[FV_VEHICLE_N_OUTPUTS + (vr == VR_MASS ? 1 : 0)];
        return FV_OK;
    }
    if (vr >= VR_FIRST_PATH && vr < VR_FIRST_PATH + 2) { /* of the inertial velocity: state only */
        double angles[2];
        fv_vehicle_path_angles(s->state, angles);
        *value = angles[vr - VR_FIRST_PATH];
        return FV_OK;
    }
    if (vr >= VR_FIRST_MODAL && vr < VR_FIRST_PATH) { /* zeta_1..6, zeta_dot_1..6, eta.., eta_dot.., gamma_1..3, gamma_dot_1..3 */
        const int index = (int)(vr - VR_FIRST_MODAL), n = inst->model.n, nt = inst->model.nt;
        if (index < 4 * FV_VEHICLE_MAX_BENDING) {
            const int block = index / FV_VEHICLE_MAX_BENDING, mode = index % FV_VEHICLE_MAX_BENDING;
            *value = mode < n ? s->state[13 + block * n + mode] : 0.0;
        } else {
            const int block = (index - 4 * FV_VEHICLE_MAX_BENDING) / FV_VEHICLE_MAX_TORSION;
            const int mode = (index - 4 * FV_VEHICLE_MAX_BENDING) % FV_VEHICLE_MAX_TORSION;
            *value = mode < nt ? s->state[13 + 4 * n + block * nt + mode] : 0.0;
        }
        return FV_OK;
    }
    compute_outputs(inst);
    *value = inst->outputs[vr - VR_FIRST_OUTPUT];
    return FV_OK;
}

static fv_status vehicle_get_integer(void *instance, unsigned int vr, int *value)
{
    vehicle_instance *inst = (vehicle_instance *)instance;
    if (vr < VR_FIRST_INTEGER || vr >= VR_FIRST_BOOLEAN) {
        return wrong_variable(inst, vr, "get integer");
    }
    *value = inst->pod.parameters.integers[vr - VR_FIRST_INTEGER];
    return FV_OK;
}

static fv_status vehicle_get_boolean(void *instance, unsigned int vr, int *value)
{
    vehicle_instance *inst = (vehicle_instance *)instance;
    if (vr == VR_MOTOR_ON) {
        *value = inst->pod.motor_on;
    } else if (vr >= VR_FIRST_BOOLEAN && vr < VR_FIRST_STRING) {
        *value = inst->pod.parameters.booleans[vr - VR_FIRST_BOOLEAN];
    } else if (vr == VR_VARIABLE_MASS) {
        *value = inst->pod.parameters.variable_mass;
    } else {
        return wrong_variable(inst, vr, "get boolean");
    }
    return FV_OK;
}

static fv_status vehicle_get_string(void *instance, unsigned int vr, const char **value)
{
    vehicle_instance *inst = (vehicle_instance *)instance;
    if (vr < VR_FIRST_STRING || vr >= VR_FIRST_INPUT) {
        return wrong_variable(inst, vr, "get string");
    }
    *value = inst->pod.strings[vr - VR_FIRST_STRING];
    return FV_OK;
}

static fv_status vehicle_enter_initialization(void *instance, double start_time)
{
    vehicle_instance *inst = (vehicle_instance *)instance;
    fv_status status = FV_OK;
    if (isfinite(start_time)) {
        inst->pod.time = start_time;
    } else {
        char a[64];
        repr(a, sizeof a, start_time);
        fv_log(&inst->sink, FV_ERROR, FV_LOG_ERROR, "startTime = %s s is not finite; using 0 s", a);
        status = FV_ERROR;
    }
    inst->pod.phase = 1;
    return status;
}

static fv_status vehicle_exit_initialization(void *instance)
{
    vehicle_instance *inst = (vehicle_instance *)instance;
    vehicle_pod *s = &inst->pod;
    char message[900];
    s->problem = 0;
    s->problem_message[0] = '\0';
    s->phase = 2;
    inst->outputs_valid = 0;
    if (ensure_model(inst, message, sizeof message) != FV_OK) {
        s->problem = 1;
        (void)snprintf(s->problem_message, sizeof s->problem_message, "invalid parameter: %s", message);
        fv_log(&inst->sink, FV_ERROR, FV_LOG_ERROR, "%s", s->problem_message);
        return FV_ERROR;
    }
    return FV_OK;
}

static fv_status vehicle_do_step(void *instance, double current_time, double step_size)
{
    vehicle_instance *inst = (vehicle_instance *)instance;
    vehicle_pod *s = &inst->pod;
    fv_vehicle_inputs in;
    double trial[FV_VEHICLE_MAX_STATE], ratio, h, impulse;
    char message[512], t_text[64], h_text[64], step_text[64];
    long n_substeps, k;
    int i;
    if (s->problem) {
        fv_log(&inst->sink, FV_ERROR, FV_LOG_ERROR, "%s", s->problem_message);
        return FV_ERROR;
    }
    if (!(isfinite(current_time) && isfinite(step_size) && step_size >= 0.0)) {
        repr(t_text, sizeof t_text, current_time);
        repr(h_text, sizeof h_text, step_size);
        fv_log(&inst->sink, FV_ERROR, FV_LOG_ERROR,
               "doStep(currentCommunicationPoint = %s s, communicationStepSize = %s s) rejected: a time must be "
               "finite and a step >= 0", t_text, h_text);
        return FV_ERROR;
    }
    if (s->phase != 2 || !s->has_model || !inst->assembled) {
        fv_log(&inst->sink, FV_ERROR, FV_LOG_ERROR, "doStep before a successful initialization");
        return FV_ERROR;
    }
    in = current_inputs(s);
    if (check_inputs(&in, message, sizeof message) != 0) {
        repr(t_text, sizeof t_text, current_time);
        fv_log(&inst->sink, FV_DISCARD, FV_LOG_DISCARD, "doStep at t = %s s rejected: %s", t_text, message);
        return FV_DISCARD;
    }
    /* integrate.substep_count */
    ratio = step_size / s->parameters.reals[P_INTERNAL_STEP];
    if (!(isfinite(ratio) && ratio <= MAX_SUBSTEPS + 0.5)) {
        repr(step_text, sizeof step_text, s->parameters.reals[P_INTERNAL_STEP]);
        repr(t_text, sizeof t_text, current_time);
        repr(h_text, sizeof h_text, step_size);
        fv_log(&inst->sink, FV_DISCARD, FV_LOG_DISCARD,
               "doStep at t = %s s rejected: an interval of %s s would take more than 1000000 RK4 steps of "
               "internal_step = %s s; use shorter intervals or a longer step", t_text, h_text, step_text);
        return FV_DISCARD;
    }
    /* ceil: no sub-step longer than internal_step; a ratio within 1e-9 of a whole number counts as it */
    n_substeps = (long)ceil(ratio * (1.0 - 1e-9));
    if (n_substeps < 1) {
        n_substeps = 1;
    }
    h = step_size / (double)n_substeps;
    {
        double air[8];
        fv_vehicle_air_data(s->state, &in, air);
        if (!(air[3] > MIN_AIRSPEED_M_S)) {
            char north[64], east[64], down[64];
            repr(t_text, sizeof t_text, current_time);
            fv_format_g(in.wind_north, north, sizeof north);
            fv_format_g(in.wind_east, east, sizeof east);
            fv_format_g(in.wind_down, down, sizeof down);
            fv_log(&inst->sink, FV_DISCARD, FV_LOG_DISCARD,
                   "doStep at t = %s s rejected: the airspeed is zero (the wind inputs wind_north, wind_east, "
                   "wind_down = %s, %s, %s m/s equal the vehicle's velocity); the air data divide by it", t_text,
                   north, east, down);
            return FV_DISCARD;
        }
    }
    memcpy(trial, s->state, sizeof trial);
    impulse = s->impulse;
    if (inst->vm != NULL) { /* the delivered impulse integrated with the state (SPEC section 12) */
        for (k = 0; k < n_substeps; ++k) {
            fv_vehicle_vm_step_impulse(inst->vm, trial, &impulse, h, &in);
        }
    } else {
        for (k = 0; k < n_substeps; ++k) {
            fv_vehicle_step(&inst->model, trial, h, &in);
        }
    }
    for (i = 0; i < s->n_state; ++i) {
        if (!isfinite(trial[i])) {
            repr(t_text, sizeof t_text, current_time);
            repr(h_text, sizeof h_text, step_size);
            fv_log(&inst->sink, FV_DISCARD, FV_LOG_DISCARD,
                   "state became non-finite in the step from t = %s s (h = %s s); the state stays at the start of "
                   "the step", t_text, h_text);
            return FV_DISCARD;
        }
    }
    memcpy(s->state, trial, sizeof trial);
    s->impulse = impulse;
    s->time = current_time + step_size;
    inst->outputs_valid = 0;
    return FV_OK;
}

static void *vehicle_state(void *instance)
{
    return &((vehicle_instance *)instance)->pod;
}

static fv_status vehicle_state_restored(void *instance)
{
    vehicle_instance *inst = (vehicle_instance *)instance;
    vehicle_pod *s = &inst->pod;
    char message[1024];
    inst->outputs_valid = 0;
    s->problem_message[sizeof s->problem_message - 1] = '\0';
    s->strings[0][FV_MAX_STRING - 1] = '\0';
    s->strings[1][FV_MAX_STRING - 1] = '\0';
    if (s->format != STATE_FORMAT || s->phase < 0 || s->phase > 2 || s->n_state < 0 ||
        s->n_state > FV_VEHICLE_MAX_STATE ||
        s->parameters.integers[I_N_ELEMENTS] != inst->data->n_elements) {
        fv_log(&inst->sink, FV_ERROR, FV_LOG_ERROR, "FMU state rejected: not a state of this FlexibleVehicle");
        return FV_ERROR;
    }
    if (s->has_model) {
        double speed_of_sound;
        if (check_parameters(inst, &s->model_parameters, message, sizeof message, &speed_of_sound) != 0 ||
            assemble(inst, &s->model_parameters, message, sizeof message) != 0 || inst->model.size != s->n_state) {
            fv_log(&inst->sink, FV_ERROR, FV_LOG_ERROR, "FMU state rejected: its model does not fit (%s)", message);
            s->has_model = 0;
            return FV_ERROR;
        }
    }
    return FV_OK;
}

const fv_model_class fv_flexible_vehicle_class = {
    "FlexibleVehicle",
    "{flexvehicle-standalone-FlexibleVehicle}",
    variables,
    N_VARIABLES,
    sizeof(vehicle_pod),
    vehicle_instantiate,
    vehicle_free,
    vehicle_reset,
    vehicle_set_real,
    vehicle_get_real,
    vehicle_set_integer,
    vehicle_get_integer,
    vehicle_set_boolean,
    vehicle_get_boolean,
    vehicle_set_string,
    vehicle_get_string,
    vehicle_enter_initialization,
    vehicle_exit_initialization,
    vehicle_do_step,
    vehicle_state,
    vehicle_state_restored,
};
