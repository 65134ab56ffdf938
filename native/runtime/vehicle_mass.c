/*
 * vehicle_mass.c -- the propellant burn (SPEC section 12) on the C vehicle model.
 *
 * flexvehicle.propellant.VariableMassModel in C, on the vm_* records that
 * flexvehicle.runtime_data.variable_mass_records exports: the constant-mass model of every burned
 * fraction f_k is assembled exactly as fv_vehicle_model_setup assembles the constant-mass one (same
 * run-time options), and between two neighbouring fractions every parameter the Python interpolates
 * is interpolated the same way, (b - a) w + a with w the weight of f_k+1: the placed term matrices
 * (over the union of the fractions' sparse patterns), mass, CG station, inertias, the mode values at
 * the fin, nose and sensor stations and the fin and sensor arms. At a grid fraction (w = 0 or 1) the
 * fraction's own model is used, as the Python does. The variable-mass rigid terms are
 * fv_vehicle_rhs_burning (vehicle_model.c) with the mass properties (1 - w) a + w b and their slopes
 * d/df. The burned fraction of the monolithic run is f(t) = impulse(t) / I_total
 * (fv_vehicle_impulse_ns: propellant.impulse_ns), the mass flow df/dt = T / I_total.
 * The internal loads of the burn (fv_vehicle_vm_loads) are flexvehicle.loads.LoadRecorder's with
 * fractions: the vehicle_loads.c loads of every fraction's model, on that fraction's m(s) and i_x(s)
 * (vm_element_mass, vm_element_roll_inertia), the two around the fraction blended linearly.
 * tests/test_runtime_variable_mass.py ties this file to propellant.py and loads.py.
 */
#include "vehicle.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

struct fv_vehicle_vm {
    const fv_vehicle_data *data; /* with vm_n fractions */
    int own_data;
    int n_fractions;
    double total_impulse;
    fv_vehicle_model *models;    /* one per fraction */
    fv_vehicle_model work;       /* the interpolated model */
    fv_vehicle_data work_data;
    int n_entries;               /* of the union sparse pattern */
    double *base, *diff;         /* [n_fractions][n_entries], [n_fractions - 1][n_entries] */
    double (*props)[4];          /* mass, cg, inertia_pitch, inertia_roll per fraction */
    double (*prop_slopes)[4];    /* d/df per interval */
    /* the last selection */
    int have_current;
    double current_fraction;
    const fv_vehicle_model *current;
    double current_props[8];     /* mass, cg, I, I_x, then dcg/df, dI/df, dI_x/df (index 5..7), unused 4 */
};

/* ------------------------------------------------------------------ set-up */
static void dense_row(const fv_vehicle_model *model, int term, int placed_row, double *row)
{
    const fv_sparse_row *r = model->rows + model->term_row_start[term];
    const fv_sparse_row *const end = model->rows + model->term_row_start[term + 1];
    int c, e;
    for (c = 0; c < model->n_y; ++c) row[c] = 0.0;
    for (; r < end; ++r) {
        if (r->row == placed_row) {
            for (e = r->first; e < r->last; ++e) row[model->cols[e]] = model->values[e];
        }
    }
}

fv_vehicle_vm *fv_vehicle_vm_create(const fv_vehicle_data *data, int own_data, const fv_vehicle_options *options,
                                    double total_impulse, char *error, size_t error_size)
{
    fv_vehicle_vm *vm;
    const fv_vehicle_data *at;
    int n, k, m, pr, c, n_rows_total = 0, bound = 0;
    double row[FV_VEHICLE_MAX_Y];
    if (data == NULL || data->vm_n < 2) {
        (void)snprintf(error, error_size, "variable mass: the vehicle data carry no propellant burn (no vm_* records: "
                       "the vehicle has no propellant block)");
        return NULL;
    }
    if (!(isfinite(total_impulse) && total_impulse > 0.0)) {
        (void)snprintf(error, error_size, "variable mass: total impulse = %g N s must be > 0", total_impulse);
        return NULL;
    }
    n = data->vm_n;
    at = (const fv_vehicle_data *)data->vm_at;
    vm = (fv_vehicle_vm *)calloc(1, sizeof *vm);
    if (vm == NULL) {
        (void)snprintf(error, error_size, "variable mass: out of memory");
        return NULL;
    }
    vm->data = data;
    vm->n_fractions = n;
    vm->total_impulse = total_impulse;
    vm->models = (fv_vehicle_model *)calloc((size_t)n, sizeof *vm->models);
    vm->props = (double (*)[4])calloc((size_t)n, sizeof *vm->props);
    vm->prop_slopes = (double (*)[4])calloc((size_t)n, sizeof *vm->prop_slopes);
    if (vm->models == NULL || vm->props == NULL || vm->prop_slopes == NULL) {
        (void)snprintf(error, error_size, "variable mass: out of memory");
        goto fail;
    }
    for (k = 0; k < n; ++k) {
        if (fv_vehicle_model_setup(&vm->models[k], &at[k], options, error, error_size) != 0) {
            goto fail;
        }
        {
            const int n_rows = vm->models[k].term_row_start[vm->models[k].n_terms];
            bound += n_rows > 0 ? vm->models[k].rows[n_rows - 1].last : 0;
        }
        vm->props[k][0] = at[k].mass;
        vm->props[k][1] = at[k].cg;
        vm->props[k][2] = at[k].inertia_pitch;
        vm->props[k][3] = at[k].inertia_roll;
    }
    for (k = 0; k + 1 < n; ++k) { /* np.diff(props) / np.diff(fractions) */
        for (m = 0; m < 4; ++m) {
            vm->prop_slopes[k][m] = (vm->props[k + 1][m] - vm->props[k][m]) /
                                    (data->vm_fractions[k + 1] - data->vm_fractions[k]);
        }
    }
    vm->base = (double *)calloc((size_t)n * (size_t)bound + 1u, sizeof(double));
    vm->diff = (double *)calloc((size_t)n * (size_t)bound + 1u, sizeof(double));
    if (vm->base == NULL || vm->diff == NULL) {
        (void)snprintf(error, error_size, "variable mass: out of memory");
        goto fail;
    }
    /* the interpolated model: fraction 0's, with the union of the fractions' sparse patterns */
    memcpy(&vm->work, &vm->models[0], sizeof vm->work);
    vm->work_data = at[0];
    vm->work.data = &vm->work_data;
    for (k = 0; k < vm->work.n_terms; ++k) {
        vm->work.term_row_start[k] = n_rows_total;
        for (pr = 0; pr < vm->work.n_rows; ++pr) {
            int used[FV_VEHICLE_MAX_Y] = {0}, count = 0;
            for (m = 0; m < n; ++m) {
                dense_row(&vm->models[m], k, pr, row);
                for (c = 0; c < vm->work.n_y; ++c) used[c] |= row[c] != 0.0;
            }
            for (c = 0; c < vm->work.n_y; ++c) count += used[c];
            if (count == 0) continue;
            vm->work.rows[n_rows_total].row = pr;
            vm->work.rows[n_rows_total].first = vm->n_entries;
            vm->work.rows[n_rows_total].last = vm->n_entries + count;
            for (m = 0; m < n; ++m) {
                int e = vm->n_entries;
                dense_row(&vm->models[m], k, pr, row);
                for (c = 0; c < vm->work.n_y; ++c) {
                    if (used[c]) {
                        vm->base[(size_t)m * bound + e] = row[c];
                        if (m == 0) vm->work.cols[e] = c;
                        e++;
                    }
                }
            }
            vm->n_entries += count;
            n_rows_total++;
        }
    }
    vm->work.term_row_start[vm->work.n_terms] = n_rows_total;
    /* compact to [fraction][n_entries] and the differences of neighbours */
    for (m = 1; m < n; ++m) {
        memmove(vm->base + (size_t)m * vm->n_entries, vm->base + (size_t)m * bound,
                sizeof(double) * (size_t)vm->n_entries);
    }
    for (m = 0; m + 1 < n; ++m) {
        int e;
        for (e = 0; e < vm->n_entries; ++e) {
            vm->diff[(size_t)m * vm->n_entries + e] =
                vm->base[(size_t)(m + 1) * vm->n_entries + e] - vm->base[(size_t)m * vm->n_entries + e];
        }
    }
    vm->own_data = own_data;
    return vm;

fail:
    free(vm->models);
    free(vm->props);
    free(vm->prop_slopes);
    free(vm->base);
    free(vm->diff);
    free(vm);
    return NULL;
}

void fv_vehicle_vm_free(fv_vehicle_vm *vm)
{
    if (vm == NULL) return;
    if (vm->own_data) fv_vehicle_data_free((fv_vehicle_data *)vm->data);
    free(vm->models);
    free(vm->props);
    free(vm->prop_slopes);
    free(vm->base);
    free(vm->diff);
    free(vm);
}

int fv_vehicle_vm_set_total_impulse(fv_vehicle_vm *vm, double total_impulse)
{
    if (!(isfinite(total_impulse) && total_impulse > 0.0)) return -1;
    vm->total_impulse = total_impulse;
    return 0;
}

const fv_vehicle_model *fv_vehicle_vm_base(const fv_vehicle_vm *vm)
{
    return &vm->models[0];
}

/* ------------------------------------------------------------------ interpolation */
static double lerp(double a, double b, double w)
{
    return (b - a) * w + a; /* the Python's diff * w + base */
}

static void lerp_array(double *out, const double *a, const double *b, int count, double w)
{
    int i;
    for (i = 0; i < count; ++i) out[i] = lerp(a[i], b[i], w);
}

static void select_fraction(fv_vehicle_vm *vm, double fraction)
{
    /* VariableMassModel.segment and _entry */
    const double *fractions = vm->data->vm_fractions;
    const int n = vm->n_fractions;
    double f = fraction, w;
    int i, lo, hi, k;
    if (vm->have_current && fraction == vm->current_fraction) return;
    f = f > 0.0 ? f : 0.0; /* min(1, max(0, f)): NaN gives 0 */
    f = f < 1.0 ? f : 1.0;
    lo = 0;
    hi = n; /* bisect_right(fractions, f) */
    while (lo < hi) {
        int mid = lo + (hi - lo) / 2;
        if (f < fractions[mid]) hi = mid; else lo = mid + 1;
    }
    i = lo - 1;
    if (i > n - 2) i = n - 2;
    if (i < 0) i = 0;
    w = (f - fractions[i]) / (fractions[i + 1] - fractions[i]);
    for (k = 0; k < 4; ++k) {
        vm->current_props[k] = (1.0 - w) * vm->props[i][k] + w * vm->props[i + 1][k];
        vm->current_props[4 + k] = vm->prop_slopes[i][k];
    }
    if (w == 0.0 || w == 1.0) {
        vm->current = &vm->models[w == 0.0 ? i : i + 1];
    } else {
        const fv_vehicle_model *a = &vm->models[i], *b = &vm->models[i + 1];
        fv_vehicle_model *out = &vm->work;
        const fv_vehicle_data *da = a->data, *db = b->data;
        const double *base = vm->base + (size_t)i * vm->n_entries, *diff = vm->diff + (size_t)i * vm->n_entries;
        int e;
        for (e = 0; e < vm->n_entries; ++e) out->values[e] = diff[e] * w + base[e];
        vm->work_data.mass = lerp(da->mass, db->mass, w);
        vm->work_data.cg = lerp(da->cg, db->cg, w);
        vm->work_data.inertia_roll = lerp(da->inertia_roll, db->inertia_roll, w);
        vm->work_data.inertia_pitch = lerp(da->inertia_pitch, db->inertia_pitch, w);
        for (k = 0; k < 4; ++k) lerp_array(out->thrust_rows[k], a->thrust_rows[k], b->thrust_rows[k], out->n_y, w);
        lerp_array(out->theta_fin, a->theta_fin, b->theta_fin, out->nt, w);
        lerp_array(out->theta_nose, a->theta_nose, b->theta_nose, out->nt, w);
        lerp_array(out->theta_imu, a->theta_imu, b->theta_imu, out->nt, w);
        lerp_array(out->phi_nose, a->phi_nose, b->phi_nose, out->n, w);
        lerp_array(out->fin_modal_gain, a->fin_modal_gain, b->fin_modal_gain, out->n, w);
        lerp_array(out->phi_imu, a->phi_imu, b->phi_imu, out->n, w);
        lerp_array(out->dphi_imu, a->dphi_imu, b->dphi_imu, out->n, w);
        out->fin_arm = lerp(a->fin_arm, b->fin_arm, w);
        out->imu_arm = lerp(a->imu_arm, b->imu_arm, w);
        vm->current = out;
    }
    vm->have_current = 1;
    vm->current_fraction = fraction;
}

const fv_vehicle_model *fv_vehicle_vm_model_at(fv_vehicle_vm *vm, double fraction)
{
    select_fraction(vm, fraction);
    return vm->current;
}

/* ------------------------------------------------------------------ evaluation */
double fv_vehicle_impulse_ns(const fv_thrust_curve *curve, double t)
{
    /* propellant.impulse_ns */
    const double local = t - curve->ignition_time_s;
    double total = 0.0;
    size_t index;
    if (!curve->is_table) {
        if (local <= curve->start_s) return 0.0;
        return curve->thrust_scale * curve->constant_thrust_n * (local < curve->end_s ? local : curve->end_s);
    }
    if (local <= curve->time_s[0]) return 0.0;
    for (index = 0; index + 1 < curve->n_points; ++index) {
        const double t0 = curve->time_s[index], t1 = curve->time_s[index + 1];
        const double f0 = curve->thrust_n[index], f1 = curve->thrust_n[index + 1];
        double end, f_end;
        if (local <= t0) break;
        end = local < t1 ? local : t1;
        f_end = f0 + (f1 - f0) * (end - t0) / (t1 - t0);
        total += 0.5 * (f0 + f_end) * (end - t0);
    }
    return curve->thrust_scale * total;
}

double fv_vehicle_vm_fraction(const fv_vehicle_vm *vm, double impulse)
{
    const double f = impulse / vm->total_impulse;
    return f > 0.0 ? (f < 1.0 ? f : 1.0) : 0.0;
}

void fv_vehicle_vm_rhs(fv_vehicle_vm *vm, const double *state, const fv_vehicle_inputs *inputs, double fraction,
                       double rate, double *derivative)
{
    fv_vehicle_burn burn;
    select_fraction(vm, fraction);
    burn.rate = isnan(rate) ? inputs->thrust / vm->total_impulse : rate;
    burn.propellant_mass = vm->data->vm_propellant_mass;
    burn.cg_station = vm->current_props[1];
    burn.inertia_roll = vm->current_props[3];
    burn.d_cg_df = vm->current_props[5];
    burn.d_inertia_df = vm->current_props[6];
    burn.d_roll_df = vm->current_props[7];
    fv_vehicle_rhs_burning(vm->current, state, inputs, &burn, derivative);
}

static void held_stage(fv_vehicle_vm *vm, const double *y, const fv_vehicle_inputs *inputs, double t, double time,
                       double fraction, double rate, double *k)
{
    /* VariableMassModel.step's derivative(time, y) */
    double f = fraction + rate * (time - t);
    f = f < 1.0 ? f : 1.0;
    fv_vehicle_vm_rhs(vm, y, inputs, f, f < 1.0 ? rate : 0.0, k);
}

void fv_vehicle_vm_steps(fv_vehicle_vm *vm, double *y, double t_start, double h, int n_steps,
                         const fv_vehicle_inputs *inputs, double fraction, double rate)
{
    double k1[FV_VEHICLE_MAX_STATE], k2[FV_VEHICLE_MAX_STATE], k3[FV_VEHICLE_MAX_STATE], k4[FV_VEHICLE_MAX_STATE];
    double stage[FV_VEHICLE_MAX_STATE] = {0.0};
    const double half = 0.5 * h, sixth = h / 6.0;
    const int size = vm->models[0].size;
    int s, i;
    for (s = 0; s < n_steps; ++s) {
        const double t = t_start + (double)s * h, f0 = fraction + rate * ((double)s * h);
        double norm;
        held_stage(vm, y, inputs, t, t, f0, rate, k1);
        for (i = 0; i < size; ++i) stage[i] = y[i] + half * k1[i];
        held_stage(vm, stage, inputs, t, t + half, f0, rate, k2);
        for (i = 0; i < size; ++i) stage[i] = y[i] + half * k2[i];
        held_stage(vm, stage, inputs, t, t + half, f0, rate, k3);
        for (i = 0; i < size; ++i) stage[i] = y[i] + h * k3[i];
        held_stage(vm, stage, inputs, t, t + h, f0, rate, k4);
        for (i = 0; i < size; ++i) y[i] = y[i] + sixth * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
        norm = sqrt(y[6] * y[6] + y[7] * y[7] + y[8] * y[8] + y[9] * y[9]);
        for (i = 6; i < 10; ++i) y[i] /= norm;
    }
}

static void impulse_stage(fv_vehicle_vm *vm, const double *y, double impulse, const fv_vehicle_inputs *inputs,
                          double *k, double *k_impulse)
{
    /* VariableMassModel.step_with_impulse's derivative: f = min(1, max(0, J / I_total)), dJ/dt = T */
    const double f = fv_vehicle_vm_fraction(vm, impulse);
    fv_vehicle_vm_rhs(vm, y, inputs, f, f < 1.0 ? inputs->thrust / vm->total_impulse : 0.0, k);
    *k_impulse = inputs->thrust;
}

void fv_vehicle_vm_step_impulse(fv_vehicle_vm *vm, double *y, double *impulse, double h,
                                const fv_vehicle_inputs *inputs)
{
    double k1[FV_VEHICLE_MAX_STATE], k2[FV_VEHICLE_MAX_STATE], k3[FV_VEHICLE_MAX_STATE], k4[FV_VEHICLE_MAX_STATE];
    double stage[FV_VEHICLE_MAX_STATE] = {0.0}, j1, j2, j3, j4, norm;
    const double half = 0.5 * h, sixth = h / 6.0, j = *impulse;
    const int size = vm->models[0].size;
    int i;
    impulse_stage(vm, y, j, inputs, k1, &j1);
    for (i = 0; i < size; ++i) stage[i] = y[i] + half * k1[i];
    impulse_stage(vm, stage, j + half * j1, inputs, k2, &j2);
    for (i = 0; i < size; ++i) stage[i] = y[i] + half * k2[i];
    impulse_stage(vm, stage, j + half * j2, inputs, k3, &j3);
    for (i = 0; i < size; ++i) stage[i] = y[i] + h * k3[i];
    impulse_stage(vm, stage, j + h * j3, inputs, k4, &j4);
    for (i = 0; i < size; ++i) y[i] = y[i] + sixth * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
    *impulse = j + sixth * (j1 + 2.0 * (j2 + j3) + j4);
    norm = sqrt(y[6] * y[6] + y[7] * y[7] + y[8] * y[8] + y[9] * y[9]);
    for (i = 6; i < 10; ++i) y[i] /= norm;
}

void fv_vehicle_vm_outputs(fv_vehicle_vm *vm, const double *state, const fv_vehicle_inputs *inputs, double fraction,
                           double *outputs)
{
    /* VariableMassModel.outputs: the quasi-steady model's, then the burn's */
    double rate, l_n, f;
    select_fraction(vm, fraction);
    fv_vehicle_outputs(vm->current, state, inputs, outputs);
    rate = inputs->thrust / vm->total_impulse;
    l_n = vm->data->nozzle_station - vm->current_props[1];
    f = fraction > 0.0 ? fraction : 0.0;
    outputs[FV_VEHICLE_N_OUTPUTS] = f < 1.0 ? f : 1.0;
    outputs[FV_VEHICLE_N_OUTPUTS + 1] = vm->current_props[0];
    outputs[FV_VEHICLE_N_OUTPUTS + 2] = vm->current_props[1];
    outputs[FV_VEHICLE_N_OUTPUTS + 3] = vm->current_props[2];
    outputs[FV_VEHICLE_N_OUTPUTS + 4] =
        -vm->data->vm_propellant_mass * rate * l_n * l_n - vm->current_props[6] * rate;
}

void fv_vehicle_vm_imu_rates(fv_vehicle_vm *vm, const double *state, double fraction, double *rates)
{
    select_fraction(vm, fraction);
    fv_vehicle_imu_rates(vm->current, state, rates);
}

int fv_vehicle_vm_run(fv_vehicle_vm *vm, const fv_vehicle_environment *environment, double *state,
                      const double *times, int n_steps, double limit_rad, int *reason)
{
    fv_vehicle_environment burning = *environment;
    burning.variable_mass = vm;
    return fv_vehicle_run(&vm->models[0], &burning, state, times, n_steps, limit_rad, reason);
}

/* ------------------------------------------------------------------ binding helpers */
fv_vehicle_vm *fv_vehicle_vm_new(const unsigned char *bytes, size_t size, const fv_vehicle_options *options,
                                 double total_impulse, char *error, size_t error_size)
{
    fv_vehicle_data *data = fv_vehicle_data_parse(bytes, size, error, error_size);
    fv_vehicle_vm *vm;
    if (data == NULL) return NULL;
    vm = fv_vehicle_vm_create(data, 1, options, total_impulse, error, error_size);
    if (vm == NULL) fv_vehicle_data_free(data);
    return vm;
}

int fv_vehicle_vm_size(const fv_vehicle_vm *vm)
{
    return vm->models[0].size;
}

int fv_vehicle_vm_fraction_count(const fv_vehicle_vm *vm)
{
    return vm->n_fractions;
}

/* ------------------------------------------------------------------ internal loads of the burn */
/* flexvehicle.loads.LoadRecorder with fractions: the LoadModel of every quasi-steady model (each
   fraction's data carries its m(s) and i_x(s): vm_element_mass, vm_element_roll_inertia), and
   the loads of the two models around the burned fraction blended linearly. */
size_t fv_vehicle_vm_load_stations_size(const fv_vehicle_vm *vm, int n_stations)
{
    return (size_t)vm->n_fractions * (size_t)n_stations * sizeof(fv_vehicle_load_station);
}

int fv_vehicle_vm_load_stations_setup(const fv_vehicle_vm *vm, const double *stations, int n_stations,
                                      fv_vehicle_load_station *out, char *error, size_t error_size)
{
    int k, j;
    for (k = 0; k < vm->n_fractions; ++k) {
        for (j = 0; j < n_stations; ++j) {
            if (fv_vehicle_load_station_setup(&vm->models[k], stations[j], out + (size_t)k * n_stations + j, error,
                                              error_size) != 0) {
                return -1;
            }
        }
    }
    return 0;
}

#define FV_VM_LOAD_CHUNK 32

void fv_vehicle_vm_loads(const fv_vehicle_vm *vm, const fv_vehicle_load_station *stations, int n_stations,
                         const double *state, const fv_vehicle_inputs *inputs, double fraction, double *out)
{
    /* LoadRecorder.loads: f = min(1, max(0, f)) (NaN gives 0), i = min(bisect_right(f_k, f) - 1,
       n - 2), w = (f - f_i) / (f_i+1 - f_i); w = 0: model i's loads, else (1 - w) a + w b */
    const double *fractions = vm->data->vm_fractions;
    const int n = vm->n_fractions;
    double f = fraction > 0.0 ? fraction : 0.0, w, b[FV_VEHICLE_N_LOADS * FV_VM_LOAD_CHUNK];
    int lo = 0, hi = n, i, j, c;
    f = f < 1.0 ? f : 1.0;
    while (lo < hi) {
        const int mid = lo + (hi - lo) / 2;
        if (f < fractions[mid]) hi = mid; else lo = mid + 1;
    }
    i = lo - 1;
    if (i > n - 2) i = n - 2;
    if (i < 0) i = 0;
    w = (f - fractions[i]) / (fractions[i + 1] - fractions[i]);
    fv_vehicle_loads(&vm->models[i], stations + (size_t)i * n_stations, n_stations, state, inputs, out);
    if (w == 0.0) {
        return;
    }
    for (j = 0; j < n_stations; j += FV_VM_LOAD_CHUNK) {
        const int count = n_stations - j < FV_VM_LOAD_CHUNK ? n_stations - j : FV_VM_LOAD_CHUNK;
        double *a = out + (size_t)FV_VEHICLE_N_LOADS * j;
        fv_vehicle_loads(&vm->models[i + 1], stations + (size_t)(i + 1) * n_stations + j, count, state, inputs, b);
        for (c = 0; c < FV_VEHICLE_N_LOADS * count; ++c) a[c] = (1.0 - w) * a[c] + w * b[c];
    }
}
