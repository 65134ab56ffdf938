/*
 * vehicle_sim.c -- the monolithic simulation's stepping in C (flexvehicle.simulate, default mode).
 *
 * flexvehicle.simulate evaluates the atmosphere (at the current altitude) and the thrust (at the
 * current time) at every RK4 stage, and splits a step at the thrust breakpoints with the one-sided
 * limits of integrate.rk4_step_across_breakpoints. This file does the same on the C vehicle model,
 * so that `flexvehicle simulate --runtime c` gives the Python results without a Python call per
 * stage. The atmosphere is fv_us1976 (atmosphere.c: flexvehicle.atmosphere.us1976_scalar), the thrust
 * fv_thrust_n (thrust.c: flexvehicle.thrust.ThrustCurve.thrust_n_scalar).
 */
#include "vehicle.h"

#include <math.h>
#include <string.h>

int fv_vehicle_environment_inputs(const fv_vehicle_environment *environment, double t, double altitude, int side,
                                  fv_vehicle_inputs *inputs)
{
    double density, speed_of_sound;
    if (fv_vehicle_us1976(altitude, environment->temperature_offset, &density, &speed_of_sound) != 0) {
        return -1;
    }
    inputs->thrust = fv_thrust_n(&environment->thrust, t, side);
    inputs->motor_on = inputs->thrust > 0.0;
    inputs->air_density = density;
    inputs->speed_of_sound = speed_of_sound;
    inputs->wind_north = environment->wind[0];
    inputs->wind_east = environment->wind[1];
    inputs->wind_down = environment->wind[2];
    inputs->fin_pitch = inputs->fin_yaw = inputs->fin_roll = 0.0;
    return 0;
}

static int staged_rhs(const fv_vehicle_model *model, const fv_vehicle_environment *environment, double t,
                      const double *y, int side, double *derivative)
{
    fv_vehicle_inputs inputs;
    if (fv_vehicle_environment_inputs(environment, t, -y[2], side, &inputs) != 0) {
        return -1;
    }
    if (environment->variable_mass != NULL) { /* the burn (vehicle_mass.c): f(t) = impulse(t) / I_total */
        fv_vehicle_vm *vm = environment->variable_mass;
        const double impulse = fv_vehicle_impulse_ns(&environment->thrust, t);
        fv_vehicle_vm_rhs(vm, y, &inputs, fv_vehicle_vm_fraction(vm, impulse), NAN, derivative);
        return 0;
    }
    fv_vehicle_rhs(model, y, &inputs, derivative);
    return 0;
}

int fv_vehicle_staged_step(const fv_vehicle_model *model, const fv_vehicle_environment *environment, double *state,
                           double t, double h)
{
    const double t_end = t + h, tolerance = 1e-9 * fabs(h);
    const int size = model->size;
    double y[FV_VEHICLE_MAX_STATE], k1[FV_VEHICLE_MAX_STATE], k2[FV_VEHICLE_MAX_STATE], k3[FV_VEHICLE_MAX_STATE];
    double k4[FV_VEHICLE_MAX_STATE], stage[FV_VEHICLE_MAX_STATE];
    double ends[64], end_times[64], start, start_time, at_end = t_end, norm;
    int n_ends = 0, have_at_end = 0, have_at_start = 0, b, piece, i;
    memcpy(y, state, sizeof(double) * (size_t)size);
    start_time = t;
    for (b = 0; b < environment->n_breakpoints; ++b) {
        const double bp = environment->breakpoints[b];
        if (bp < t - tolerance || bp > t_end + tolerance) continue; /* outside [first, last) */
        if (t + tolerance < bp && bp < t_end - tolerance && n_ends < 62) ends[n_ends++] = bp;
        if (!have_at_end && fabs(bp - t_end) <= tolerance) { at_end = bp; have_at_end = 1; }
        if (!have_at_start && fabs(bp - t) <= tolerance) { start_time = bp; have_at_start = 1; }
    }
    for (i = 0; i < n_ends; ++i) end_times[i] = ends[i];
    ends[n_ends] = t_end;
    end_times[n_ends] = at_end;
    n_ends++;
    start = t;
    for (piece = 0; piece < n_ends; ++piece) {
        const double piece_end = ends[piece], evaluation_time = end_times[piece];
        const double length = piece_end - start, half = 0.5 * length, sixth = length / 6.0;
        /* rk4_step of the piece: first stage from the right at its start, last from the left at its end */
        if (staged_rhs(model, environment, start_time, y, 1, k1) != 0) return -1;
        for (i = 0; i < size; ++i) stage[i] = y[i] + half * k1[i];
        if (staged_rhs(model, environment, start + half, stage, 0, k2) != 0) return -1;
        for (i = 0; i < size; ++i) stage[i] = y[i] + half * k2[i];
        if (staged_rhs(model, environment, start + half, stage, 0, k3) != 0) return -1;
        for (i = 0; i < size; ++i) stage[i] = y[i] + length * k3[i];
        if (staged_rhs(model, environment, evaluation_time, stage, -1, k4) != 0) return -1;
        for (i = 0; i < size; ++i) y[i] = y[i] + sixth * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
        start = start_time = piece_end;
    }
    norm = sqrt(y[6] * y[6] + y[7] * y[7] + y[8] * y[8] + y[9] * y[9]);
    for (i = 6; i < 10; ++i) y[i] /= norm;
    memcpy(state, y, sizeof(double) * (size_t)size);
    return 0;
}

int fv_vehicle_run(const fv_vehicle_model *model, const fv_vehicle_environment *environment, double *state,
                   const double *times, int n_steps, double limit_rad, int *reason)
{
    fv_vehicle_inputs wind_only;
    int k, i;
    memset(&wind_only, 0, sizeof wind_only);
    wind_only.air_density = 1.0;
    wind_only.speed_of_sound = 1.0;
    wind_only.wind_north = environment->wind[0];
    wind_only.wind_east = environment->wind[1];
    wind_only.wind_down = environment->wind[2];
    *reason = 0;
    for (k = 1; k <= n_steps; ++k) {
        double air[8];
        if (fv_vehicle_staged_step(model, environment, state, times[k - 1], times[k] - times[k - 1]) != 0) {
            *reason = 1;
            return k - 1;
        }
        for (i = 0; i < model->size; ++i) {
            if (!isfinite(state[i])) {
                *reason = 2;
                return k;
            }
        }
        fv_vehicle_air_data(state, &wind_only, air);
        if (fabs(air[4]) > limit_rad || fabs(air[5]) > limit_rad) {
            *reason = 3;
            return k;
        }
    }
    return n_steps;
}

static void set_wind(fv_vehicle_environment *local, fv_vehicle_inputs *wind_only, const double *wind)
{
    local->wind[0] = wind_only->wind_north = wind[0];
    local->wind[1] = wind_only->wind_east = wind[1];
    local->wind[2] = wind_only->wind_down = wind[2];
}

/* one recorded row (fv_vehicle_run_record_loads): time, outputs, state, inputs, wind, path
   components, then the internal loads at the n_stations stations (of the same state and inputs) */
static int record_row(const fv_vehicle_model *model, const fv_vehicle_environment *local, const fv_wind_field *field,
                      const fv_vehicle_load_station *stations, int n_stations, double t, const double *state,
                      double *row)
{
    fv_vehicle_inputs inputs;
    double *r = row;
    int i;
    if (fv_vehicle_environment_inputs(local, t, -state[2], 0, &inputs) != 0) return -1;
    *r++ = t;
    fv_vehicle_outputs(model, state, &inputs, r);
    r += FV_VEHICLE_N_OUTPUTS;
    for (i = 0; i < model->size; ++i) *r++ = state[i];
    *r++ = inputs.thrust;
    *r++ = inputs.motor_on ? 1.0 : 0.0;
    *r++ = inputs.air_density;
    *r++ = inputs.speed_of_sound;
    *r++ = inputs.wind_north;
    *r++ = inputs.wind_east;
    *r++ = inputs.wind_down;
    if (field != NULL) {
        fv_wind_path_components(field, r);
    } else {
        r[0] = r[1] = r[2] = 0.0;
    }
    r += 3;
    if (n_stations > 0) {
        fv_vehicle_loads(model, stations, n_stations, state, &inputs, r);
    }
    return 0;
}

int fv_vehicle_record_width(const fv_vehicle_model *model)
{
    return 1 + FV_VEHICLE_N_OUTPUTS + model->size + 10;
}

int fv_vehicle_run_record(const fv_vehicle_model *model, const fv_vehicle_environment *environment,
                          fv_wind_field *field, const double *normals, int n_normals, int *used, double *wind,
                          double *state, const double *times, int n_steps, int first_index, int record_every,
                          int last_index, double limit_rad, double *rows, int max_rows, int *n_rows, int *reason)
{
    return fv_vehicle_run_record_loads(model, environment, field, normals, n_normals, used, wind, state, times,
                                       n_steps, first_index, record_every, last_index, limit_rad, NULL, 0, rows,
                                       max_rows, n_rows, reason);
}

int fv_vehicle_run_record_loads(const fv_vehicle_model *model, const fv_vehicle_environment *environment,
                                fv_wind_field *field, const double *normals, int n_normals, int *used, double *wind,
                                double *state, const double *times, int n_steps, int first_index, int record_every,
                                int last_index, double limit_rad, const fv_vehicle_load_station *stations,
                                int n_stations, double *rows, int max_rows, int *n_rows, int *reason)
{
    /* flexvehicle.simulate's default-mode loop: the wind is held over each step; with a field,
       after the step the field advances by the airspeed at the step's start times its length, at
       the altitude of the start, and the new wind is the field rotated by the start's path angles */
    fv_vehicle_environment local = *environment;
    fv_vehicle_inputs wind_only;
    const int width = fv_vehicle_record_width(model) + FV_VEHICLE_N_LOADS * (n_stations > 0 ? n_stations : 0);
    int k, i;
    memset(&wind_only, 0, sizeof wind_only);
    wind_only.air_density = 1.0;
    wind_only.speed_of_sound = 1.0;
    *reason = 0;
    *used = 0;
    *n_rows = 0;
    set_wind(&local, &wind_only, wind);
    for (k = 1; k <= n_steps; ++k) {
        double air[8], angles[2] = {0.0, 0.0}, airspeed = 0.0, altitude = 0.0, h = times[k] - times[k - 1];
        const int index = first_index + k;
        if (field != NULL) {
            fv_vehicle_air_data(state, &wind_only, air);
            airspeed = air[3];
            altitude = -state[2];
            fv_vehicle_path_angles(state, angles);
        }
        if (fv_vehicle_staged_step(model, &local, state, times[k - 1], h) != 0) {
            *reason = 1;
            return k - 1;
        }
        for (i = 0; i < model->size; ++i) {
            if (!isfinite(state[i])) {
                *reason = 2;
                return k;
            }
        }
        if (field != NULL) {
            int consumed = *used + 5 <= n_normals ? fv_wind_advance(field, airspeed * h, altitude, normals + *used) : -1;
            if (consumed < 0) {   /* the caller gives 5 normals per step, the distance is finite: defensive */
                *reason = 4;
                return k;
            }
            *used += consumed;
            fv_wind_ned(field, angles[0], angles[1], wind);
            set_wind(&local, &wind_only, wind);
        }
        fv_vehicle_air_data(state, &wind_only, air);
        if (fabs(air[4]) > limit_rad || fabs(air[5]) > limit_rad) {
            *reason = 3;
        }
        if (*reason == 3 || index % record_every == 0 || index == last_index) {
            if (*n_rows >= max_rows || record_row(model, &local, field, stations, n_stations, times[k], state, rows + (size_t)*n_rows * (size_t)width) != 0) {
                *reason = 5;   /* no room, or the inputs refused the state: the caller records it */
                return k;
            }
            ++*n_rows;
        }
        if (*reason == 3) return k;
    }
    return n_steps;
}
