/*
 * vehicle.h -- the FlexibleVehicle model of the standalone C runtime (SPEC sections 4, 8, 10, 11).
 *
 * The C code evaluates the constants that flexvehicle.runtime_data exports from a built
 * flexvehicle.dynamics.FlexibleVehicleModel (a versioned binary data file, resources/vehicle.fvd):
 *   vehicle_data.c   reads and validates the data file (bounded; a short or corrupt file is an error);
 *   vehicle_model.c  assembles the term matrices of FlexibleVehicleModel._init_term_matrices for the
 *                    run-time parameters (mode counts, damping, stiffness scale, options) into sparse
 *                    rows, and evaluates the right-hand side, RK4 step, outputs and initial state
 *                    exactly as flexvehicle.dynamics does;
 *   vehicle_fmu.c    the fv_model_class adapter: variables with the value references of the Python
 *                    FMU (fmu/flexiblevehicle_fmu.py), parameter checks with its messages, doStep.
 * The functions below besides the class are for the in-process binding and the tests
 * (src/flexvehicle/runtime/vehicle.py).
 */
#ifndef FV_VEHICLE_H
#define FV_VEHICLE_H

#include <stddef.h>

#include "fv_model.h"
#include "thrust.h"
#include "wind.h"

#ifdef __cplusplus
extern "C" {
#endif

#define FV_VEHICLE_MAX_BENDING 6
#define FV_VEHICLE_MAX_TORSION 3
#define FV_VEHICLE_MAX_STATE (13 + 4 * FV_VEHICLE_MAX_BENDING + 2 * FV_VEHICLE_MAX_TORSION)
#define FV_VEHICLE_MAX_PARTS 8
#define FV_VEHICLE_MAX_TERMS (2 * FV_VEHICLE_MAX_PARTS + 10)
#define FV_VEHICLE_MAX_ROWS (4 * FV_VEHICLE_MAX_BENDING + 2 * FV_VEHICLE_MAX_TORSION + 4)
#define FV_VEHICLE_MAX_Y (4 * FV_VEHICLE_MAX_BENDING + 2 * FV_VEHICLE_MAX_TORSION + 5)
#define FV_VEHICLE_N_INPUTS 10
#define FV_VEHICLE_DATA_FILE "vehicle.fvd"
/* Largest data file accepted (a 1000-element, 6 + 3 mode vehicle is about 120 kB). */
#define FV_VEHICLE_MAX_DATA_BYTES (64L * 1024L * 1024L)

extern const fv_model_class fv_flexible_vehicle_class;

/* ------------------------------------------------------------------ exported data (immutable) */
typedef struct {
    int n_terms;
    int n_inputs;
    int inputs[3];            /* variable index (0 alpha, 1 beta, 2 mach) of each position */
    const int *exponents;     /* 3 per term, in the order of inputs */
    const double *coefficients;
} fv_ganam_model;

typedef struct {
    int nb, nt, n_elements, n_parts;
    double mass, cg, inertia_roll, inertia_pitch;
    double area, diameter, length;
    double fin_station, nozzle_station, axial_station, imu_station_default;
    double clp, fin_cn_delta, fin_cy_delta, fin_cl_delta;
    double bending_damping_default, torsion_damping_default, gravity;
    const double *bending_omega, *bending_mass, *torsion_omega, *torsion_inertia;
    const double *part_fixed, *part_centroid, *part_x, *part_xx;
    const double *part_phi, *part_x_phi, *part_dphi, *part_x_dphi;   /* [part][nb] */
    const double *part_phi_phi, *part_phi_dphi;                      /* [part][nb][nb] */
    const double *nozzle_phi, *nozzle_dphi, *nozzle_geometric;       /* [nb], [nb], [nb][nb] */
    const double *axial_phi, *axial_dphi, *axial_geometric;
    const double *phi_nose, *phi_fin, *theta_fin, *theta_nose;
    const double *nodes;          /* n_elements + 1 */
    const double *bending_dofs;   /* [nb][2 (n_elements + 1)] */
    const double *torsion_dofs;   /* [nt][n_elements + 1] */
    fv_ganam_model aero[7];       /* CA_motor_on, CA_motor_off, CY, CN, Cl, Cm, Cn */
    int aero_max_exponent[3];
    int n_cn_alpha, n_cm_alpha;
    const double *cn_alpha_coefficients, *cm_alpha_coefficients;
    const int *cn_alpha_exponents, *cm_alpha_exponents;
    int max_lift_exponent;
    const char *vehicle_file, *aero_model_file;   /* NUL-terminated copies */
    /* internal loads (runtime_data.load_records; has_loads 0: an older data file without them) */
    int has_loads;
    const double *load_gauss;                          /* 4 points in [0, 1], 4 weights */
    const double *element_mass, *element_roll_inertia; /* [element][left, right] */
    const int *part_shape;                             /* 0 uniform, 1 ramp_up, 2 ramp_down, 3 point */
    const double *part_start, *part_end;
    void *storage;                /* one allocation holding everything above */
    /* variable mass (SPEC section 12; the vm_* records, absent: vm_n = 0): the data of the
       quasi-steady model at each burned fraction vm_fractions[k], vm_at[k] (fv_vehicle_data *,
       copies of this struct with the fraction's mass properties and modes) */
    int vm_n;
    const double *vm_fractions;
    double vm_propellant_mass;
    void *vm_at;
} fv_vehicle_data;

/* Parse a data file's bytes; returns NULL with a message in `error` on any problem. */
fv_vehicle_data *fv_vehicle_data_parse(const unsigned char *bytes, size_t size, char *error, size_t error_size);
/* Read resource_dir/vehicle.fvd (regular file, bounded size) and parse it. */
fv_vehicle_data *fv_vehicle_data_read(const char *resource_dir, char *error, size_t error_size);
void fv_vehicle_data_free(fv_vehicle_data *data);

/* ------------------------------------------------------------------ run-time configuration */
typedef struct {
    int n, nt;                     /* modes carried (0, 0 for the rigid vehicle) */
    double bending_damping, torsion_damping, stiffness_scale, imu_station;
    int axial_force_follower, geometric_stiffness;
    /* thrust misalignment [rad] and lateral CG offset [m] (ModelOptions; 0 = none) */
    double thrust_misalignment_pitch, thrust_misalignment_yaw, cg_offset_y, cg_offset_z;
} fv_vehicle_options;

/* Sparse row of one term: out[row] += c_term * sum(values[k] * y[cols[k]]) */
typedef struct {
    int row;          /* placed row of the elastic derivative (and the four increments) */
    int first, last;  /* its entries: values[first..last), cols[first..last) */
} fv_sparse_row;

typedef struct {
    const fv_vehicle_data *data;
    fv_vehicle_options options;
    int n, nt, n_el, n_y, n_rows, n_out, n_terms, size;
    int thrust_term;
    /* lift-part weights (FlexibleVehicleModel._init_lift_parts) */
    int free_0, free_1;
    double fixed_fraction_sum, fixed_centroid_moment, centroid_1, centroid_2;
    /* dense unplaced term matrices [term][n_out][n_y] (FlexibleVehicleModel.term_matrices) */
    double term_matrices[FV_VEHICLE_MAX_TERMS * (2 * FV_VEHICLE_MAX_BENDING + FV_VEHICLE_MAX_TORSION + 4) * FV_VEHICLE_MAX_Y];
    /* sparse placed stack: per term a list of rows, per row its entries */
    int term_row_start[FV_VEHICLE_MAX_TERMS + 1];
    fv_sparse_row rows[FV_VEHICLE_MAX_TERMS * FV_VEHICLE_MAX_ROWS];
    int cols[FV_VEHICLE_MAX_TERMS * FV_VEHICLE_MAX_ROWS * FV_VEHICLE_MAX_Y];
    double values[FV_VEHICLE_MAX_TERMS * FV_VEHICLE_MAX_ROWS * FV_VEHICLE_MAX_Y];
    /* thrust increments (unplaced rows r_fy..r_mz of the thrust term), dense over y */
    double thrust_rows[4][FV_VEHICLE_MAX_Y];
    /* station values */
    double theta_fin[FV_VEHICLE_MAX_TORSION], theta_nose[FV_VEHICLE_MAX_TORSION];
    double phi_nose[FV_VEHICLE_MAX_BENDING], fin_modal_gain[FV_VEHICLE_MAX_BENDING];
    double phi_imu[FV_VEHICLE_MAX_BENDING], dphi_imu[FV_VEHICLE_MAX_BENDING];
    double theta_imu[FV_VEHICLE_MAX_TORSION];
    double fin_arm, imu_arm;
    /* thrust misalignment and CG offset (FlexibleVehicleModel._init_misalignment) */
    double thrust_direction[3], nozzle_arm, nozzle_modal_gain[FV_VEHICLE_MAX_BENDING], cg_offset[2];
    int thrust_misaligned, has_cg_offset;
} fv_vehicle_model;

/* Inputs in FlightInputs order: thrust, motor_on, air_density, speed_of_sound, wind_north,
   wind_east, wind_down, fin_pitch, fin_yaw, fin_roll. */
typedef struct {
    double thrust;
    int motor_on;
    double air_density, speed_of_sound;
    double wind_north, wind_east, wind_down;
    double fin_pitch, fin_yaw, fin_roll;
} fv_vehicle_inputs;

/* Initial conditions (InitialConditions, angles in rad). */
typedef struct {
    double altitude, mach, flight_path_angle, heading, alpha, beta, roll, p, q, r, north, east;
} fv_vehicle_conditions;

/* Every derived output (FlexibleVehicleModel.outputs), in the order of fv_vehicle_output_names. */
#define FV_VEHICLE_N_OUTPUTS 40
extern const char *const fv_vehicle_output_names[FV_VEHICLE_N_OUTPUTS];

/* Assemble the model for options; returns 0, or -1 with a message in error. */
int fv_vehicle_model_setup(fv_vehicle_model *model, const fv_vehicle_data *data, const fv_vehicle_options *options,
                           char *error, size_t error_size);
void fv_vehicle_rhs(const fv_vehicle_model *model, const double *state, const fv_vehicle_inputs *inputs,
                    double *derivative);
void fv_vehicle_step(const fv_vehicle_model *model, double *state, double h, const fv_vehicle_inputs *inputs);
void fv_vehicle_outputs(const fv_vehicle_model *model, const double *state, const fv_vehicle_inputs *inputs,
                        double *outputs);
void fv_vehicle_imu_rates(const fv_vehicle_model *model, const double *state, double *rates);
/* flight path angle and heading [rad] of the inertial velocity state[3..5] (NED; heading in
   (-pi, pi]): flexvehicle.turbulence.velocity_angles, the FMU outputs of SPEC section 13 */
void fv_vehicle_path_angles(const double *state, double *angles);
/* air data: u, v, w, airspeed, alpha, beta, mach, dynamic_pressure */
void fv_vehicle_air_data(const double *state, const fv_vehicle_inputs *inputs, double *air);
void fv_vehicle_lift_part_weights(const fv_vehicle_model *model, double mach, double *weights);
void fv_vehicle_lift_slope_and_margin(const fv_vehicle_data *data, double mach, double *cn_alpha, double *margin);
void fv_vehicle_coefficients(const fv_vehicle_data *data, double alpha, double beta, double mach, int motor_on,
                             double *coefficients);
void fv_vehicle_initial_state(const fv_vehicle_model *model, const fv_vehicle_conditions *conditions,
                              double speed_of_sound, double *state);
/* U.S. Standard Atmosphere 1976 (atmosphere.h fv_us1976): density and speed of sound; 0 or -1 out of range. */
int fv_vehicle_us1976(double altitude, double temperature_offset, double *density, double *speed_of_sound);

/* Python's repr() of a float (pyrepr.h fv_repr_double), for messages equal to the Python FMU's. */
void fv_vehicle_repr(char *buffer, size_t size, double value);

/* -- in-process binding helpers (ctypes) -- */
fv_vehicle_model *fv_vehicle_model_new(const unsigned char *bytes, size_t size, const fv_vehicle_options *options,
                                       char *error, size_t error_size);
void fv_vehicle_model_free(fv_vehicle_model *model);
int fv_vehicle_model_size(const fv_vehicle_model *model);
int fv_vehicle_model_term_count(const fv_vehicle_model *model);
/* copy the dense term matrices (n_terms x n_out x n_y) */
void fv_vehicle_model_term_matrices(const fv_vehicle_model *model, double *out);
/* monolithic loop helpers: n RK4 steps with held inputs */
void fv_vehicle_steps(const fv_vehicle_model *model, double *state, double h, int n_steps,
                      const fv_vehicle_inputs *inputs);


/* ------------------------------------------------------------------ the monolithic simulation (vehicle_sim.c) */
/* flexvehicle.simulate.Environment: US 1976 + dT at the vehicle's altitude, the motor, a constant wind */
typedef struct fv_vehicle_vm fv_vehicle_vm;

typedef struct {
    fv_thrust_curve thrust;      /* thrust.h (fv_thrust_n: ThrustCurve.thrust_n_scalar) */
    double temperature_offset;
    double wind[3];
    const double *breakpoints;   /* sorted: ThrustCurve.breakpoints_s */
    int n_breakpoints;
    fv_vehicle_vm *variable_mass; /* NULL: constant mass; else the burn at f(t) = impulse(t) / I_total */
} fv_vehicle_environment;

int fv_vehicle_environment_inputs(const fv_vehicle_environment *environment, double t, double altitude, int side,
                                  fv_vehicle_inputs *inputs);
/* integrate.rk4_step_across_breakpoints with the environment at every stage, then the quaternion
   renormalized; 0, or -1 when the atmosphere is left (state unchanged) */
int fv_vehicle_staged_step(const fv_vehicle_model *model, const fv_vehicle_environment *environment, double *state,
                           double t, double h);
/* Steps from times[0] to times[k] (k <= n_steps), stopping after the first step that leaves the
   atmosphere (reason 1, state at its start), turns the state non-finite (2) or exceeds the
   |alpha|, |beta| limit (3); reason 0: all steps done. Returns the steps completed. */
int fv_vehicle_run(const fv_vehicle_model *model, const fv_vehicle_environment *environment, double *state,
                   const double *times, int n_steps, double limit_rad, int *reason);
/* fv_vehicle_run with a wind field (turbulence, gust: wind.h; NULL: the environment's constant wind)
   and the rows recorded in C, flexvehicle.simulate's default-mode loop. wind (in/out, NED [m/s]) is
   held over each step; with a field, after the step the field advances by airspeed x step at the
   start's altitude, taking normals[*used..] (5 per advance; the caller gives 5 per step), and the
   new wind is the field at the start's path angles. Step k is grid index first_index + k; a row
   (fv_vehicle_record_width doubles: t, the FV_VEHICLE_N_OUTPUTS outputs, the state, thrust,
   motor_on, density, speed of sound, the wind NED, the path components) is recorded after steps
   whose index is a multiple of record_every or last_index, and after a step beyond the limit.
   Reasons as fv_vehicle_run, and 4: the field refused the advance, 5: a row could not be
   recorded (no room, or the environment refused the state) -- both after step k, returned. */
int fv_vehicle_record_width(const fv_vehicle_model *model);
int fv_vehicle_run_record(const fv_vehicle_model *model, const fv_vehicle_environment *environment,
                          fv_wind_field *field, const double *normals, int n_normals, int *used, double *wind,
                          double *state, const double *times, int n_steps, int first_index, int record_every,
                          int last_index, double limit_rad, double *rows, int max_rows, int *n_rows, int *reason);

/* ------------------------------------------------------------------ internal loads (vehicle_loads.c, SPEC section 12) */
/* flexvehicle.loads.LoadModel at one station: every integral over [0, s) (4-point Gauss on every
   piece between mesh nodes and the cut, the Hermite modes), for the model's mode counts */
typedef struct {
    double station;
    double m[2], m_lev[2];             /* int m, int m x; int m lever, int m x lever */
    double m_phi[FV_VEHICLE_MAX_BENDING], m_x_phi[FV_VEHICLE_MAX_BENDING], m_phi_lev[FV_VEHICLE_MAX_BENDING];
    double ix, ix_theta[FV_VEHICLE_MAX_TORSION];
    double g[FV_VEHICLE_MAX_PARTS][2], g_lev[FV_VEHICLE_MAX_PARTS][2];
    double g_phi[FV_VEHICLE_MAX_PARTS][FV_VEHICLE_MAX_BENDING], g_dphi[FV_VEHICLE_MAX_PARTS][FV_VEHICLE_MAX_BENDING];
    double g_phi_lev[FV_VEHICLE_MAX_PARTS][FV_VEHICLE_MAX_BENDING];
    double g_dphi_lev[FV_VEHICLE_MAX_PARTS][FV_VEHICLE_MAX_BENDING];
    double phi_cut[FV_VEHICLE_MAX_BENDING];
} fv_vehicle_load_station;

/* Number of load components and their order (flexvehicle.loads.LOAD_NAMES): force_x, shear_y,
   shear_z [N], torque, bending_y, bending_z [N m] (resultants on the part ahead of the cut). */
#define FV_VEHICLE_N_LOADS 6

/* Precompute the integrals of a station in [0, L]; 0, or -1 with a message (outside the body,
   not finite, or a data file without the load records). */
int fv_vehicle_load_station_setup(const fv_vehicle_model *model, double station, fv_vehicle_load_station *out,
                                  char *error, size_t error_size);
size_t fv_vehicle_load_station_size(void);
/* The loads at n stations for one state and input set: out[6 k + c] (LoadModel.loads). */
void fv_vehicle_loads(const fv_vehicle_model *model, const fv_vehicle_load_station *stations, int n,
                      const double *state, const fv_vehicle_inputs *inputs, double *out);
/* fv_vehicle_run_record with the internal loads of every recorded row appended (n_stations > 0):
   a row is fv_vehicle_record_width + FV_VEHICLE_N_LOADS * n_stations doubles, the loads
   fv_vehicle_loads gives (station-major: out[6 k + c]) for the row's state and inputs (those of
   its outputs), at the stations set up by fv_vehicle_load_station_setup (flexvehicle.loads.
   LoadRecorder's columns and envelope, in one call per block of rows). */
int fv_vehicle_run_record_loads(const fv_vehicle_model *model, const fv_vehicle_environment *environment,
                                fv_wind_field *field, const double *normals, int n_normals, int *used, double *wind,
                                double *state, const double *times, int n_steps, int first_index, int record_every,
                                int last_index, double limit_rad, const fv_vehicle_load_station *stations,
                                int n_stations, double *rows, int max_rows, int *n_rows, int *reason);
/* What the loads need from the model (vehicle_model.c): the derivative, the forces and moments
   (every non-gravitational force, body axes; moments about the CG), the air data and the axial
   aerodynamic force, as fv_vehicle_rhs computes them. */
void fv_vehicle_load_quantities(const fv_vehicle_model *model, const double *state, const fv_vehicle_inputs *inputs,
                                double *derivative, double *forces, double *moments, double *air, double *fx_aero);
/* the bending and torsion modes at a station (the Hermite and linear shape functions) */
/* The bending modes 1..n and their slopes at xi in [0, 1] of element e (structure._hermite on the
 * nodal dofs): shared by the stations of the sensors and of the loads. */
void fv_vehicle_element_bending(const fv_vehicle_data *data, int e, double xi, int n, double *phi, double *dphi);
void fv_vehicle_station_modes(const fv_vehicle_data *data, double s, int n, int nt, double *phi, double *dphi,
                              double *theta);

/* ------------------------------------------------------------------ variable mass (vehicle_mass.c) */
/* flexvehicle.propellant.VariableMassModel: the models of the burned fractions of the data's vm_*
   records, interpolated linearly in f, with the variable-mass rigid terms. */
#define FV_VEHICLE_N_VM_OUTPUTS 5   /* burned_fraction, mass, cg_station, inertia_pitch, jet_damping */

/* The variable-mass rigid terms at one evaluation (propellant.VariableMassModel._terms). */
typedef struct {
    double rate;                 /* df/dt [1/s] (0: constant mass at this fraction) */
    double propellant_mass;      /* m_p0 [kg] */
    double cg_station, inertia_roll;              /* interpolated [m], [kg m^2] */
    double d_cg_df, d_inertia_df, d_roll_df;      /* slopes of the interpolation */
} fv_vehicle_burn;

/* fv_vehicle_rhs plus the jet damping, dI/dt, moving-CG and exhaust Coriolis terms (vehicle_model.c) */
void fv_vehicle_rhs_burning(const fv_vehicle_model *model, const double *state, const fv_vehicle_inputs *inputs,
                            const fv_vehicle_burn *burn, double *derivative);

/* The variable-mass model of data with vm_* records, for options and the motor's total impulse
   [N s]; NULL with a message on any problem. It keeps a pointer to data (owned when own_data). */
fv_vehicle_vm *fv_vehicle_vm_create(const fv_vehicle_data *data, int own_data, const fv_vehicle_options *options,
                                    double total_impulse, char *error, size_t error_size);
void fv_vehicle_vm_free(fv_vehicle_vm *vm);
int fv_vehicle_vm_set_total_impulse(fv_vehicle_vm *vm, double total_impulse);
const fv_vehicle_model *fv_vehicle_vm_base(const fv_vehicle_vm *vm);
/* the (interpolated) model at a burned fraction (valid until the next call) */
const fv_vehicle_model *fv_vehicle_vm_model_at(fv_vehicle_vm *vm, double fraction);
/* impulse [N s] the curve has delivered by flight time t (propellant.impulse_ns) */
double fv_vehicle_impulse_ns(const fv_thrust_curve *curve, double t);
/* burned fraction min(1, max(0, impulse / I_total)) of a delivered impulse [N s] (BurnSchedule.fraction) */
double fv_vehicle_vm_fraction(const fv_vehicle_vm *vm, double impulse);
/* rate: df/dt [1/s], or NaN for thrust / I_total */
void fv_vehicle_vm_rhs(fv_vehicle_vm *vm, const double *state, const fv_vehicle_inputs *inputs, double fraction,
                       double rate, double *derivative);
/* n RK4 steps of h from t with held inputs, the fraction f0 + rate (time - t) growing linearly
   (VariableMassModel.step, called as flexvehicle.simulate's input-hold loop does) */
void fv_vehicle_vm_steps(fv_vehicle_vm *vm, double *state, double t, double h, int n_steps,
                         const fv_vehicle_inputs *inputs, double fraction, double rate);
/* one RK4 step of the state and the delivered impulse J [N s] (dJ/dt = thrust) with held inputs, the
   burned fraction J / I_total at every stage (VariableMassModel.step_with_impulse: the FMU's doStep) */
void fv_vehicle_vm_step_impulse(fv_vehicle_vm *vm, double *state, double *impulse, double h,
                                const fv_vehicle_inputs *inputs);
/* outputs: the 40 of fv_vehicle_outputs, then FV_VEHICLE_N_VM_OUTPUTS */
void fv_vehicle_vm_outputs(fv_vehicle_vm *vm, const double *state, const fv_vehicle_inputs *inputs, double fraction,
                           double *outputs);
void fv_vehicle_vm_imu_rates(fv_vehicle_vm *vm, const double *state, double fraction, double *rates);
/* fv_vehicle_run with the burn: f(t) from the environment's thrust curve */
int fv_vehicle_vm_run(fv_vehicle_vm *vm, const fv_vehicle_environment *environment, double *state,
                      const double *times, int n_steps, double limit_rad, int *reason);
/* binding helpers */
fv_vehicle_vm *fv_vehicle_vm_new(const unsigned char *bytes, size_t size, const fv_vehicle_options *options,
                                 double total_impulse, char *error, size_t error_size);
int fv_vehicle_vm_size(const fv_vehicle_vm *vm);
int fv_vehicle_vm_fraction_count(const fv_vehicle_vm *vm);
/* The internal loads of the burning vehicle (flexvehicle.loads.LoadRecorder with fractions): the
   integrals of n stations for every fraction's model, out[k * n + j] (fraction-major, a buffer of
   fv_vehicle_vm_load_stations_size bytes); 0, or -1 with a message (a station outside the body, a
   data file without the per-fraction mass distribution vm_element_mass). */
size_t fv_vehicle_vm_load_stations_size(const fv_vehicle_vm *vm, int n_stations);
int fv_vehicle_vm_load_stations_setup(const fv_vehicle_vm *vm, const double *stations, int n_stations,
                                      fv_vehicle_load_station *out, char *error, size_t error_size);
/* The loads at the n stations at a burned fraction: those of the two fractions' models around it
   blended linearly (the fraction clipped to [0, 1]), out[6 j + c] as fv_vehicle_loads. */
void fv_vehicle_vm_loads(const fv_vehicle_vm *vm, const fv_vehicle_load_station *stations, int n_stations,
                         const double *state, const fv_vehicle_inputs *inputs, double fraction, double *out);

#ifdef __cplusplus
}
#endif

#endif /* FV_VEHICLE_H */
