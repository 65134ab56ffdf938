/*
 * autopilot.c -- the rate-damping autopilot, line for line after flexvehicle.autopilot (see its
 * module docstring for the control law, the notch and the actuator): the same operations in
 * the same order, so the samples, the notch and the limited (RK4) actuator steps give the same
 * doubles; the exact actuator update uses a matrix exponential of its own (Taylor series with
 * scaling and squaring) where the Python uses scipy's expm, so there the two agree to a few
 * units in the last place.
 */
#include "autopilot.h"
#include "fv_model.h"
#include "pyrepr.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

/* The same doubles as the Python: no fused multiply-add (GCC does not contract in ISO C mode;
   clang would, within an expression, unless told not to). */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

#define PI 3.141592653589793 /* math.pi */

const char *const fv_autopilot_field_names[FV_AUTOPILOT_N_NAMES] = {
    "rate_gain_s", "roll_gain_s", "sample_period_s", "notch_frequency_hz", "notch_zero_damping",
    "notch_pole_damping", "actuator_frequency_hz", "actuator_damping", "fin_limit_rad", "fin_rate_limit_rad_s",
    "schedule_pressure_pa[0]", "schedule_pressure_pa[1]", "schedule_pressure_pa[2]", "schedule_pressure_pa[3]",
    "attitude_gain[0]", "attitude_gain[1]", "attitude_gain[2]", "attitude_gain[3]", "attitude_washout_s",
    "schedule_pressure_pa"};

double *fv_autopilot_parameter_slot(fv_autopilot_parameters *p, unsigned int slot)
{
    double *const scalars[10] = {&p->rate_gain_s,           &p->roll_gain_s,         &p->sample_period_s,
                                 &p->notch_frequency_hz,    &p->notch_zero_damping,  &p->notch_pole_damping,
                                 &p->actuator_frequency_hz, &p->actuator_damping,    &p->fin_limit_rad,
                                 &p->fin_rate_limit_rad_s};
    if (slot < 10) {
        return scalars[slot];
    }
    if (slot < 10 + FV_AUTOPILOT_SCHEDULE_POINTS) {
        return &p->schedule_pressure_pa[slot - 10];
    }
    if (slot < 10 + 2 * FV_AUTOPILOT_SCHEDULE_POINTS) {
        return &p->attitude_gain[slot - 10 - FV_AUTOPILOT_SCHEDULE_POINTS];
    }
    return &p->attitude_washout_s;
}

void fv_autopilot_defaults(fv_autopilot_parameters *p)
{
    p->rate_gain_s = 0.05;
    p->roll_gain_s = 0.0;
    p->sample_period_s = 1.0e-3;
    p->notch_frequency_hz = 0.0;
    p->notch_zero_damping = 0.02;
    p->notch_pole_damping = 0.5;
    p->actuator_frequency_hz = 30.0;
    p->actuator_damping = 0.7;
    p->fin_limit_rad = 20.0 * (PI / 180.0);       /* math.radians */
    p->fin_rate_limit_rad_s = 300.0 * (PI / 180.0);
    memset(p->schedule_pressure_pa, 0, sizeof p->schedule_pressure_pa);
    memset(p->attitude_gain, 0, sizeof p->attitude_gain);
    p->attitude_washout_s = 2.0;
}

/* flexvehicle.autopilot._number(name, value, 0.0, strict) */
static int check_number(const char *name, double value, int strict, char *message, size_t size)
{
    char text[FV_REPR_SIZE];
    fv_repr_double(value, text, sizeof text);
    if (!isfinite(value)) {
        fv_format(message, size, "%s = %s must be finite", name, text);
        return -1;
    }
    if (strict && !(value > 0.0)) {
        fv_format(message, size, "%s = %s must be > 0", name, text);
        return -1;
    }
    if (!strict && !(value >= 0.0)) {
        fv_format(message, size, "%s = %s must be >= 0", name, text);
        return -1;
    }
    return 0;
}

int fv_autopilot_validate(const fv_autopilot_parameters *p, const char *const *names, char *message, size_t size)
{
    char text[FV_REPR_SIZE], nyquist[FV_REPR_SIZE];
    if (names == NULL) {
        names = fv_autopilot_field_names;
    }
    if (check_number(names[0], p->rate_gain_s, 0, message, size) || check_number(names[1], p->roll_gain_s, 0, message, size)
        || check_number(names[2], p->sample_period_s, 1, message, size)) {
        return -1;
    }
    if (!(p->sample_period_s >= 1.0e-6)) { /* flexvehicle.limits.MIN_SAMPLE_PERIOD_S: 1e-300 s gave a 3e290 Hz autopilot */
        fv_repr_double(p->sample_period_s, text, sizeof text);
        fv_format(message, size, "%s = %s s must be at least 1e-06 s", names[2], text);
        return -1;
    }
    if (check_number(names[3], p->notch_frequency_hz, 0, message, size)) {
        return -1;
    }
    if (p->notch_frequency_hz > 0.0 && !(p->notch_frequency_hz < 0.5 / p->sample_period_s)) {
        fv_repr_double(p->notch_frequency_hz, text, sizeof text);
        fv_format_g(0.5 / p->sample_period_s, nyquist, sizeof nyquist);
        fv_format(message, size, "%s = %s must be below the Nyquist frequency 1 / (2 %s) = %s Hz", names[3], text, names[2],
            nyquist);
        return -1;
    }
    if (check_number(names[4], p->notch_zero_damping, 0, message, size)
        || check_number(names[5], p->notch_pole_damping, 1, message, size)
        || check_number(names[6], p->actuator_frequency_hz, 1, message, size)
        || check_number(names[7], p->actuator_damping, 1, message, size)
        || check_number(names[8], p->fin_limit_rad, 1, message, size)
        || check_number(names[9], p->fin_rate_limit_rad_s, 1, message, size)) {
        return -1;
    }
    {
        int k;
        for (k = 0; k < FV_AUTOPILOT_SCHEDULE_POINTS; ++k) {
            if (check_number(names[10 + k], p->schedule_pressure_pa[k], 0, message, size)) {
                return -1;
            }
        }
        for (k = 0; k < FV_AUTOPILOT_SCHEDULE_POINTS; ++k) {
            if (check_number(names[10 + FV_AUTOPILOT_SCHEDULE_POINTS + k], p->attitude_gain[k], 0, message, size)) {
                return -1;
            }
        }
        for (k = 1; k < FV_AUTOPILOT_SCHEDULE_POINTS; ++k) {
            if (p->schedule_pressure_pa[k] < p->schedule_pressure_pa[k - 1]) {
                /* the tuple's repr: (a, b, c, d) */
                char tuple[4 * FV_REPR_SIZE + 16];
                size_t used = 0;
                int j;
                tuple[used++] = '(';
                for (j = 0; j < FV_AUTOPILOT_SCHEDULE_POINTS; ++j) {
                    fv_repr_double(p->schedule_pressure_pa[j], text, sizeof text);
                    used += (size_t)snprintf(tuple + used, sizeof tuple - used, "%s%s", j ? ", " : "", text);
                }
                (void)snprintf(tuple + used, sizeof tuple - used, ")");
                fv_format(message, size, "%s = %s must be non-decreasing", names[FV_AUTOPILOT_N_NAMES - 1], tuple);
                return -1;
            }
        }
    }
    if (check_number(names[18], p->attitude_washout_s, 0, message, size)) {
        return -1;
    }
    return 0;
}

/* ------------------------------------------------------------------------------ notch */
void fv_autopilot_notch_coefficients(const fv_autopilot_parameters *p, double b[3], double a[3])
{
    double omega, c, zb[3], za[3];
    int k;
    if (!(p->notch_frequency_hz > 0.0)) {
        b[0] = a[0] = 1.0;
        b[1] = b[2] = a[1] = a[2] = 0.0;
        return;
    }
    omega = 2.0 * PI * p->notch_frequency_hz;
    c = omega / tan(0.5 * omega * p->sample_period_s);
    zb[0] = c * c + 2.0 * p->notch_zero_damping * omega * c + omega * omega;
    zb[1] = -2.0 * c * c + 2.0 * omega * omega;
    zb[2] = c * c - 2.0 * p->notch_zero_damping * omega * c + omega * omega;
    za[0] = c * c + 2.0 * p->notch_pole_damping * omega * c + omega * omega;
    za[1] = -2.0 * c * c + 2.0 * omega * omega;
    za[2] = c * c - 2.0 * p->notch_pole_damping * omega * c + omega * omega;
    for (k = 0; k < 3; ++k) {
        b[k] = zb[k] / za[0];
        a[k] = za[k] / za[0];
    }
}

/* ------------------------------------------------------------------------------ outer loop */
double fv_autopilot_scheduled_gain(const fv_autopilot_parameters *p, double qbar)
{
    const double *pressures = p->schedule_pressure_pa, *gains = p->attitude_gain;
    int k;
    if (qbar <= pressures[0]) {
        return gains[0];
    }
    for (k = 1; k < FV_AUTOPILOT_SCHEDULE_POINTS; ++k) {
        if (qbar < pressures[k]) {
            const double span = pressures[k] - pressures[k - 1];
            const double fraction = (qbar - pressures[k - 1]) / span;
            return gains[k - 1] + fraction * (gains[k] - gains[k - 1]);
        }
    }
    return gains[FV_AUTOPILOT_SCHEDULE_POINTS - 1];
}

double fv_autopilot_washout_factor(const fv_autopilot_parameters *p)
{
    if (p->attitude_washout_s == 0.0) {
        return 1.0;
    }
    return exp(-p->sample_period_s / p->attitude_washout_s);
}

void fv_autopilot_sample(double state[FV_AUTOPILOT_STATE_SIZE], const double gyro[3], const fv_autopilot_parameters *p,
                         double dynamic_pressure_pa)
{
    const double roll = gyro[0], pitch = gyro[1], yaw = gyro[2];
    double filtered_pitch = pitch, filtered_yaw = yaw;
    if (p->notch_frequency_hz > 0.0) {
        double b[3], a[3], y, s1, s2;
        fv_autopilot_notch_coefficients(p, b, a);
        s1 = state[FV_AP_NOTCH_PITCH];
        s2 = state[FV_AP_NOTCH_PITCH + 1];
        y = b[0] * pitch + s1;
        state[FV_AP_NOTCH_PITCH] = b[1] * pitch - a[1] * y + s2;
        state[FV_AP_NOTCH_PITCH + 1] = b[2] * pitch - a[2] * y;
        filtered_pitch = y;
        s1 = state[FV_AP_NOTCH_YAW];
        s2 = state[FV_AP_NOTCH_YAW + 1];
        y = b[0] * yaw + s1;
        state[FV_AP_NOTCH_YAW] = b[1] * yaw - a[1] * y + s2;
        state[FV_AP_NOTCH_YAW + 1] = b[2] * yaw - a[2] * y;
        filtered_yaw = y;
    }
    {
        double command_pitch = p->rate_gain_s * filtered_pitch, command_yaw = p->rate_gain_s * filtered_yaw;
        const double w = fv_autopilot_washout_factor(p), period = p->sample_period_s;
        const double theta = w * state[FV_AP_ATTITUDE] + period * filtered_pitch;
        const double psi = w * state[FV_AP_ATTITUDE + 1] + period * filtered_yaw;
        const double k_att = fv_autopilot_scheduled_gain(p, dynamic_pressure_pa);
        state[FV_AP_ATTITUDE] = theta;
        state[FV_AP_ATTITUDE + 1] = psi;
        if (k_att != 0.0) { /* only then: the default law stays bit for bit the rate-damping one */
            command_pitch += k_att * theta;
            command_yaw += k_att * psi;
        }
        state[FV_AP_COMMAND] = command_pitch;
        state[FV_AP_COMMAND + 1] = command_yaw;
        state[FV_AP_COMMAND + 2] = -p->roll_gain_s * roll;
    }
}

/* ------------------------------------------------------------------------------ actuator */
/* exp(M) of a 3x3 matrix: Taylor series of M / 2^s (1-norm <= 1/2, 30 terms) squared s times */
static void expm3(double m[3][3], double e[3][3])
{
    double scaled[3][3], term[3][3], next[3][3], square[3][3], norm = 0.0, factor = 1.0;
    int i, j, k, n, s = 0;
    for (j = 0; j < 3; ++j) {
        double column = 0.0;
        for (i = 0; i < 3; ++i) {
            column += fabs(m[i][j]);
        }
        norm = column > norm ? column : norm;
    }
    while (norm * factor > 0.5 && s < 1100) {
        factor *= 0.5;
        ++s;
    }
    for (i = 0; i < 3; ++i) {
        for (j = 0; j < 3; ++j) {
            scaled[i][j] = m[i][j] * factor;
            term[i][j] = i == j ? 1.0 : 0.0;
            e[i][j] = term[i][j];
        }
    }
    for (n = 1; n <= 30; ++n) {
        for (i = 0; i < 3; ++i) {
            for (j = 0; j < 3; ++j) {
                double sum = 0.0;
                for (k = 0; k < 3; ++k) {
                    sum += term[i][k] * scaled[k][j];
                }
                next[i][j] = sum / (double)n;
            }
        }
        for (i = 0; i < 3; ++i) {
            for (j = 0; j < 3; ++j) {
                term[i][j] = next[i][j];
                e[i][j] += term[i][j];
            }
        }
    }
    for (; s > 0; --s) {
        for (i = 0; i < 3; ++i) {
            for (j = 0; j < 3; ++j) {
                double sum = 0.0;
                for (k = 0; k < 3; ++k) {
                    sum += e[i][k] * e[k][j];
                }
                square[i][j] = sum;
            }
        }
        memcpy(e, square, sizeof square);
    }
}

void fv_autopilot_actuator_zoh(double frequency_hz, double damping, double dt, double phi[2][2], double gamma[2])
{
    /* zero_order_hold(A, B, dt) = exp([[A, B], [0, 0]] dt) of the one-channel actuator, computed in
       the balanced coordinates (delta, delta_dot / w_a), where the block is
       w_a dt [[0, 1, 0], [-1, -2 zeta, 1], [0, 0, 0]] (norm ~ w_a dt: few or no squarings) */
    const double omega = 2.0 * PI * frequency_hz;
    const double w = omega * dt;
    double block[3][3], e[3][3];
    memset(block, 0, sizeof block);
    block[0][1] = w;
    block[1][0] = -w;
    block[1][1] = -2.0 * damping * w;
    block[1][2] = w;
    expm3(block, e);
    phi[0][0] = e[0][0];
    phi[0][1] = e[0][1] / omega;
    phi[1][0] = e[1][0] * omega;
    phi[1][1] = e[1][1];
    gamma[0] = e[0][2];
    gamma[1] = e[1][2] * omega;
}

static double clip(double x, double low, double high)
{
    /* numpy.clip: minimum(maximum(x, low), high), NaN kept */
    if (x != x) {
        return x;
    }
    x = x < low ? low : x;
    return x > high ? high : x;
}

static int unlimited(const double x[6], const double command[3], const fv_autopilot_parameters *p)
{
    const double gain = 2.0 * PI * p->actuator_frequency_hz / (2.0 * p->actuator_damping);
    const double limit = p->fin_limit_rad, rate_limit = p->fin_rate_limit_rad_s;
    int k;
    for (k = 0; k < 3; ++k) {
        const double c = command[k], position = x[2 * k], rate = x[2 * k + 1];
        if (!(fabs(c) <= limit && fabs(position) <= limit && fabs(gain * (c - position)) <= rate_limit
              && fabs(rate) <= rate_limit)) {
            return 0;
        }
    }
    return 1;
}

static void derivative(const double x[6], const double command[3], const fv_autopilot_parameters *p, double dx[6])
{
    const double omega = 2.0 * PI * p->actuator_frequency_hz;
    const double zeta = p->actuator_damping;
    int k;
    for (k = 0; k < 3; ++k) {
        const double position = x[2 * k], rate = x[2 * k + 1];
        const double limited = clip(command[k], -p->fin_limit_rad, p->fin_limit_rad);
        const double rate_command = clip(omega / (2.0 * zeta) * (limited - position), -p->fin_rate_limit_rad_s,
                                         p->fin_rate_limit_rad_s);
        dx[2 * k] = rate;
        dx[2 * k + 1] = 2.0 * zeta * omega * (rate_command - rate);
    }
}

static void hard_stop(double x[6], const fv_autopilot_parameters *p)
{
    const double limit = p->fin_limit_rad;
    int k;
    for (k = 0; k < 3; ++k) {
        const int high = x[2 * k] > limit, low = x[2 * k] < -limit;
        if (high) {
            x[2 * k] = limit;
        }
        if (low) {
            x[2 * k] = -limit;
        }
        if (high && x[2 * k + 1] > 0.0) {
            x[2 * k + 1] = 0.0;
        }
        if (low && x[2 * k + 1] < 0.0) {
            x[2 * k + 1] = 0.0;
        }
        x[2 * k + 1] = clip(x[2 * k + 1], -p->fin_rate_limit_rad_s, p->fin_rate_limit_rad_s);
    }
}

void fv_autopilot_actuator_advance(double x[6], const double command[3], const fv_autopilot_parameters *p, double dt,
                                   fv_autopilot_cache *cache)
{
    double substeps, h, y[6], k1[6], k2[6], k3[6], k4[6], stage[6];
    double count;
    int i;
    if (dt <= 0.0) {
        return;
    }
    if (unlimited(x, command, p)) {
        /* dt rounded to 12 significant digits, as the Python's cache key (and its matrices) */
        char key[40];
        double rounded, phi[2][2], gamma[2], next[6];
        (void)snprintf(key, sizeof key, "%.11e", dt);
        rounded = fv_strtod_c(key);
        if (cache != NULL && cache->valid && cache->frequency_hz == p->actuator_frequency_hz
            && cache->damping == p->actuator_damping && cache->dt == rounded) {
            memcpy(phi, cache->phi, sizeof phi);
            memcpy(gamma, cache->gamma, sizeof gamma);
        } else {
            fv_autopilot_actuator_zoh(p->actuator_frequency_hz, p->actuator_damping, rounded, phi, gamma);
            if (cache != NULL) {
                cache->valid = 1;
                cache->frequency_hz = p->actuator_frequency_hz;
                cache->damping = p->actuator_damping;
                cache->dt = rounded;
                memcpy(cache->phi, phi, sizeof phi);
                memcpy(cache->gamma, gamma, sizeof gamma);
            }
        }
        for (i = 0; i < 3; ++i) {
            const double position = x[2 * i], rate = x[2 * i + 1];
            next[2 * i] = position * phi[0][0] + rate * phi[0][1] + command[i] * gamma[0];
            next[2 * i + 1] = position * phi[1][0] + rate * phi[1][1] + command[i] * gamma[1];
        }
        if (unlimited(next, command, p)) {
            memcpy(x, next, sizeof next);
            return;
        }
    }
    substeps = ceil(dt / FV_AP_LIMITED_SUBSTEP_S - 1e-9);
    if (!(substeps >= 1.0)) {
        substeps = 1.0;
    }
    h = dt / substeps;
    memcpy(y, x, sizeof y);
    for (count = 0.0; count < substeps; count += 1.0) {
        derivative(y, command, p, k1);
        for (i = 0; i < 6; ++i) {
            stage[i] = y[i] + 0.5 * h * k1[i];
        }
        derivative(stage, command, p, k2);
        for (i = 0; i < 6; ++i) {
            stage[i] = y[i] + 0.5 * h * k2[i];
        }
        derivative(stage, command, p, k3);
        for (i = 0; i < 6; ++i) {
            stage[i] = y[i] + h * k3[i];
        }
        derivative(stage, command, p, k4);
        for (i = 0; i < 6; ++i) {
            y[i] = y[i] + (h / 6.0) * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
        }
        hard_stop(y, p);
    }
    memcpy(x, y, sizeof y);
}

/* ------------------------------------------------------------------------------ step */
int fv_autopilot_step(double state[FV_AUTOPILOT_STATE_SIZE], const double *inputs, int n_inputs,
                      const fv_autopilot_parameters *p, double dt, fv_autopilot_cache *cache, char *message,
                      size_t size)
{
    double work[FV_AUTOPILOT_STATE_SIZE], period, tolerance, remaining, advance, dynamic_pressure, injection;
    double command[3];
    int first = 1, k, finite = 1;
    if (check_number("dt", dt, 0, message, size) != 0) {
        return -1;
    }
    if (n_inputs == 3 || n_inputs == FV_AUTOPILOT_N_INPUTS) {
        for (k = 0; k < n_inputs; ++k) {
            finite = finite && isfinite(inputs[k]);
        }
    }
    if (!(n_inputs == 3 || n_inputs == FV_AUTOPILOT_N_INPUTS) || !finite) {
        /* Python: f"autopilot inputs {INPUT_NAMES} = {values.tolist()!r} must be 3 or 5 finite numbers" */
        char list[FV_AUTOPILOT_N_INPUTS * (FV_REPR_SIZE + 2) + 4], text[FV_REPR_SIZE];
        size_t used = 0;
        list[used++] = '[';
        for (k = 0; k < n_inputs && k < FV_AUTOPILOT_N_INPUTS; ++k) {
            fv_repr_double(inputs[k], text, sizeof text);
            used += (size_t)snprintf(list + used, sizeof list - used, "%s%s", k ? ", " : "", text);
        }
        (void)snprintf(list + used, sizeof list - used, "]");
        fv_format(message, size,
            "autopilot inputs ('imu_p', 'imu_q', 'imu_r', 'dynamic_pressure', 'fin_pitch_injection') = %s must be 3 "
            "or %d finite numbers",
            list, FV_AUTOPILOT_N_INPUTS);
        return -1;
    }
    dynamic_pressure = n_inputs > 3 ? inputs[3] : 0.0;
    injection = n_inputs > 4 ? inputs[4] : 0.0;
    memcpy(work, state, sizeof work);
    period = p->sample_period_s;
    tolerance = FV_AP_SAMPLE_TOLERANCE * period;
    remaining = dt;
    for (;;) {
        /* a sample when due, except within round-off of the end of the step */
        if (work[FV_AP_TIME_TO_SAMPLE] <= tolerance && (first || remaining > tolerance)) {
            fv_autopilot_sample(work, inputs, p, dynamic_pressure);
            work[FV_AP_TIME_TO_SAMPLE] += period;
        }
        first = 0;
        advance = remaining <= work[FV_AP_TIME_TO_SAMPLE] + tolerance ? remaining : work[FV_AP_TIME_TO_SAMPLE];
        memcpy(command, work + FV_AP_COMMAND, sizeof command);
        if (injection != 0.0) { /* the actuator input: the held command plus the injection */
            command[0] += injection;
        }
        fv_autopilot_actuator_advance(work + FV_AP_ACTUATOR, command, p, advance, cache);
        work[FV_AP_TIME_TO_SAMPLE] -= advance;
        remaining -= advance;
        if (remaining <= 0.0) {
            break;
        }
    }
    memcpy(state, work, sizeof work);
    return 0;
}

void fv_autopilot_outputs(const double state[FV_AUTOPILOT_STATE_SIZE], double outputs[6])
{
    outputs[0] = state[FV_AP_ACTUATOR];
    outputs[1] = state[FV_AP_ACTUATOR + 2];
    outputs[2] = state[FV_AP_ACTUATOR + 4];
    outputs[3] = state[FV_AP_COMMAND];
    outputs[4] = state[FV_AP_COMMAND + 1];
    outputs[5] = state[FV_AP_COMMAND + 2];
}
