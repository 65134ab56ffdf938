/*
 * autopilot.h -- the discrete rate-damping autopilot of SPEC section 10 (the C twin of
 * flexvehicle.autopilot): gyro rates through an optional notch (Tustin, prewarped at the notch
 * frequency), gains, zero-order hold at the sample period, a second-order fin actuator with
 * position and rate limits (exact update while no limit is active, RK4 sub-steps otherwise).
 *
 * The state vector is flexvehicle.autopilot.STATE_NAMES, in that order.
 */
#ifndef FV_AUTOPILOT_H
#define FV_AUTOPILOT_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

#define FV_AUTOPILOT_STATE_SIZE 14
#define FV_AUTOPILOT_N_PARAMETERS 10
/* state indices */
#define FV_AP_NOTCH_PITCH 0     /* 2 notch states of the pitch channel */
#define FV_AP_NOTCH_YAW 2       /* 2 notch states of the yaw channel */
#define FV_AP_COMMAND 4         /* fin_pitch_command, fin_yaw_command, fin_roll_command */
#define FV_AP_ACTUATOR 7        /* (position, rate) of pitch, yaw, roll */
#define FV_AP_TIME_TO_SAMPLE 13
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
} fv_autopilot_parameters;

/* Field names of AutopilotParameters, in order (for messages). */
extern const char *const fv_autopilot_field_names[FV_AUTOPILOT_N_PARAMETERS];

/* The cached exact actuator update of the last step length (derivable: keyed by its inputs). */
typedef struct {
    int valid;
    double frequency_hz, damping, dt;
    double phi[2][2], gamma[2];
} fv_autopilot_cache;

void fv_autopilot_defaults(fv_autopilot_parameters *parameters);

/* AutopilotParameters.validated: 0, or -1 with the message of the first bad field, the
   fields named by names[] (fv_autopilot_field_names, or the FMU's names). */
int fv_autopilot_validate(const fv_autopilot_parameters *parameters, const char *const *names, char *message,
                          size_t message_size);

/* notch_coefficients: b[3], a[3] of N(z) (b = a = (1, 0, 0) without a notch). */
void fv_autopilot_notch_coefficients(const fv_autopilot_parameters *parameters, double b[3], double a[3]);

/* The 2x2 exact (zero-order-hold) actuator update phi, gamma over dt [s] (matrix exponential). */
void fv_autopilot_actuator_zoh(double frequency_hz, double damping, double dt, double phi[2][2], double gamma[2]);

/* sample: notch update and new held commands (actuator untouched). */
void fv_autopilot_sample(double state[FV_AUTOPILOT_STATE_SIZE], const double gyro_rad_s[3],
                         const fv_autopilot_parameters *parameters);

/* actuator_advance: x = (delta, delta_dot) x 3 after dt [s] with the commands held. cache may be NULL. */
void fv_autopilot_actuator_advance(double x[6], const double command[3], const fv_autopilot_parameters *parameters,
                                   double dt, fv_autopilot_cache *cache);

/* step: the state from t to t + dt with the gyro held; 0, or -1 with Python's message (bad dt
   or inputs; state untouched). cache may be NULL. */
int fv_autopilot_step(double state[FV_AUTOPILOT_STATE_SIZE], const double gyro_rad_s[3],
                      const fv_autopilot_parameters *parameters, double dt, fv_autopilot_cache *cache,
                      char *message, size_t message_size);

/* outputs: fin positions (pitch, yaw, roll), then the held commands. */
void fv_autopilot_outputs(const double state[FV_AUTOPILOT_STATE_SIZE], double outputs[6]);

#ifdef __cplusplus
}
#endif

#endif /* FV_AUTOPILOT_H */
