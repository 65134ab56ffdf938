/*
 * autopilot.h -- the discrete rate-damping autopilot of SPEC section 10 (the C twin of
 * flexvehicle.autopilot): gyro rates through an optional notch (Tustin, prewarped at the notch
 * frequency), gains, zero-order hold at the sample period, a second-order fin actuator with
 * position and rate limits (exact update while no limit is active, RK4 sub-steps otherwise),
 * and the optional outer attitude loop (washout integrators of the filtered rates, gain
 * scheduled over the dynamic pressure) with the pitch injection at the actuator input.
 *
 * The state vector is flexvehicle.autopilot.STATE_NAMES, in that order; the inputs are
 * flexvehicle.autopilot.INPUT_NAMES (imu_p, imu_q, imu_r, dynamic_pressure, fin_pitch_injection).
 */
#ifndef FV_AUTOPILOT_H
#define FV_AUTOPILOT_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

#define FV_AUTOPILOT_STATE_SIZE 16
#define FV_AUTOPILOT_N_INPUTS 5
/* flexvehicle.autopilot.SCHEDULE_POINTS: breakpoints of the attitude-gain schedule */
#define FV_AUTOPILOT_SCHEDULE_POINTS 4
/* Scalar parameter slots: the 10 scalars, schedule_pressure_pa[0..3], attitude_gain[0..3],
   attitude_washout_s (the FMU's parameters, in the FMU's order) */
#define FV_AUTOPILOT_N_PARAMETERS 19
/* Names for messages: the FV_AUTOPILOT_N_PARAMETERS slots, then the name of the whole schedule
   (for "must be non-decreasing") */
#define FV_AUTOPILOT_N_NAMES 20
/* state indices */
#define FV_AP_NOTCH_PITCH 0     /* 2 notch states of the pitch channel */
#define FV_AP_NOTCH_YAW 2       /* 2 notch states of the yaw channel */
#define FV_AP_COMMAND 4         /* fin_pitch_command, fin_yaw_command, fin_roll_command */
#define FV_AP_ACTUATOR 7        /* (position, rate) of pitch, yaw, roll */
#define FV_AP_TIME_TO_SAMPLE 13
#define FV_AP_ATTITUDE 14       /* attitude_pitch, attitude_yaw (outer-loop integrators) [rad] */
/* Longest RK4 sub-step while a limit is active [s]; sample tolerance (fraction of the period). */
#define FV_AP_LIMITED_SUBSTEP_S 1.0e-4
#define FV_AP_SAMPLE_TOLERANCE 1.0e-9

/* flexvehicle.autopilot.AutopilotParameters, same fields in the same order. */
typedef struct {
    double rate_gain_s;
    double roll_gain_s;
    double sample_period_s;
    double notch_frequency_hz;
    double notch_zero_damping;
    double notch_pole_damping;
    double actuator_frequency_hz;
    double actuator_damping;
    double fin_limit_rad;
    double fin_rate_limit_rad_s;
    double schedule_pressure_pa[FV_AUTOPILOT_SCHEDULE_POINTS]; /* non-decreasing breakpoints [Pa] */
    double attitude_gain[FV_AUTOPILOT_SCHEDULE_POINTS];        /* K_theta at each breakpoint [rad/rad] */
    double attitude_washout_s;                                 /* tau_w [s]; 0 = pure integration */
} fv_autopilot_parameters;

/* Names of the parameter slots as Python's messages name them ("schedule_pressure_pa[0]", ...,
   then "schedule_pressure_pa"), FV_AUTOPILOT_N_NAMES entries. */
extern const char *const fv_autopilot_field_names[FV_AUTOPILOT_N_NAMES];

/* The slot'th scalar parameter (0 <= slot < FV_AUTOPILOT_N_PARAMETERS), in the order above. */
double *fv_autopilot_parameter_slot(fv_autopilot_parameters *parameters, unsigned int slot);

/* The cached exact actuator update of the last step length (derivable: keyed by its inputs). */
typedef struct {
    int valid;
    double frequency_hz, damping, dt;
    double phi[2][2], gamma[2];
} fv_autopilot_cache;

void fv_autopilot_defaults(fv_autopilot_parameters *parameters);

/* AutopilotParameters.validated: 0, or -1 with the message of the first bad field, the
   fields named by names[] (FV_AUTOPILOT_N_NAMES: fv_autopilot_field_names, or the FMU's names). */
int fv_autopilot_validate(const fv_autopilot_parameters *parameters, const char *const *names, char *message,
                          size_t message_size);

/* notch_coefficients: b[3], a[3] of N(z) (b = a = (1, 0, 0) without a notch). */
void fv_autopilot_notch_coefficients(const fv_autopilot_parameters *parameters, double b[3], double a[3]);

/* The 2x2 exact (zero-order-hold) actuator update phi, gamma over dt [s] (matrix exponential). */
void fv_autopilot_actuator_zoh(double frequency_hz, double damping, double dt, double phi[2][2], double gamma[2]);

/* scheduled_attitude_gain: K_theta at the dynamic pressure [Pa]. */
double fv_autopilot_scheduled_gain(const fv_autopilot_parameters *parameters, double dynamic_pressure_pa);

/* attitude_washout_factor: w = exp(-T / tau_w), 1 for tau_w = 0. */
double fv_autopilot_washout_factor(const fv_autopilot_parameters *parameters);

/* sample: notch update, attitude integrators and new held commands (actuator untouched). */
void fv_autopilot_sample(double state[FV_AUTOPILOT_STATE_SIZE], const double gyro_rad_s[3],
                         const fv_autopilot_parameters *parameters, double dynamic_pressure_pa);

/* actuator_advance: x = (delta, delta_dot) x 3 after dt [s] with the commands held. cache may be NULL. */
void fv_autopilot_actuator_advance(double x[6], const double command[3], const fv_autopilot_parameters *parameters,
                                   double dt, fv_autopilot_cache *cache);

/* step: the state from t to t + dt with the inputs held: n_inputs = 3 (the gyro; dynamic
   pressure and injection 0) or FV_AUTOPILOT_N_INPUTS; 0, or -1 with Python's message (bad dt or
   inputs; state untouched). cache may be NULL. */
int fv_autopilot_step(double state[FV_AUTOPILOT_STATE_SIZE], const double *inputs, int n_inputs,
                      const fv_autopilot_parameters *parameters, double dt, fv_autopilot_cache *cache,
                      char *message, size_t message_size);

/* outputs: fin positions (pitch, yaw, roll), then the held commands. */
void fv_autopilot_outputs(const double state[FV_AUTOPILOT_STATE_SIZE], double outputs[6]);

#ifdef __cplusplus
}
#endif

#endif /* FV_AUTOPILOT_H */
