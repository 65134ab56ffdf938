/*
 * vehicle_model.c -- the flexible vehicle's equations of motion (SPEC section 4), in C.
 *
 * This is flexvehicle.dynamics.FlexibleVehicleModel line for line, on the constants that
 * flexvehicle.runtime_data exports; it contains no physics the Python does not. Every elastic and
 * strip-theory term is a scalar coefficient times a constant matrix times
 * y = [zeta, zeta_d, eta, eta_d, gamma, gamma_d, alpha, beta, q, r, 1]. fv_vehicle_model_setup
 * assembles the term matrices exactly as FlexibleVehicleModel._init_term_matrices does (for the
 * run-time mode counts, damping, stiffness scale and options), places their rows where the elastic
 * derivative wants them and keeps only the non-zero entries (a few hundred of several thousand);
 * fv_vehicle_rhs forms the coefficient vector and accumulates c_k (M_k y) over the sparse rows.
 * Arithmetic expressions keep the Python's order of operations, so most results agree bit for bit
 * (the matrix products are summed in another order than numpy's BLAS: last-bit differences).
 * The equality tests (tests/test_runtime_vehicle.py) tie this file to dynamics.py.
 */
#include "vehicle.h"

#include "atmosphere.h"
#include "pyrepr.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

const char *const fv_vehicle_output_names[FV_VEHICLE_N_OUTPUTS] = {
    "north", "east", "altitude", "v_north", "v_east", "v_down", "u", "v", "w", "p", "q", "r",
    "quat_a", "quat_b", "quat_c", "quat_d", "roll", "pitch", "yaw", "alpha", "beta", "mach",
    "dynamic_pressure", "airspeed", "nose_deflection_y", "nose_deflection_z", "nose_twist", "static_margin",
    "aero_force_x", "aero_force_y", "aero_force_z", "aero_moment_x", "aero_moment_y", "aero_moment_z",
    "imu_p", "imu_q", "imu_r", "imu_ax", "imu_ay", "imu_az"};

/* ------------------------------------------------------------------ GANAM polynomials (aero.py) */
static void powers(double x, int top, double *table)
{
    int k;
    table[0] = 1.0;
    if (top >= 1) {
        table[1] = x;
    }
    for (k = 2; k <= top; ++k) {
        table[k] = table[k - 1] * x;
    }
}

static double polynomial(const fv_ganam_model *model, double pw[4][32])
{
    /* AeroModel._compile: "c1*a1*b2 + c2*m1 + ..." summed left to right, factors in input order.
       A factor of exponent 0 (or of an input the model lacks: row 3) is pw[.][0] = 1.0, and
       x * 1.0 == x exactly, so the products are those of the Python expression. */
    const double *p0 = pw[model->inputs[0] >= 0 ? model->inputs[0] : 3];
    const double *p1 = pw[model->inputs[1] >= 0 ? model->inputs[1] : 3];
    const double *p2 = pw[model->inputs[2] >= 0 ? model->inputs[2] : 3];
    const int *e = model->exponents;
    double sum = 0.0;
    int t;
    for (t = 0; t < model->n_terms; ++t, e += 3) {
        const double term = model->coefficients[t] * p0[e[0]] * p1[e[1]] * p2[e[2]];
        sum = t == 0 ? term : sum + term;
    }
    return sum;
}

void fv_vehicle_coefficients(const fv_vehicle_data *data, double alpha, double beta, double mach, int motor_on,
                             double *coefficients)
{
    double pw[4][32];
    int k;
    pw[3][0] = 1.0;
    powers(alpha, data->aero_max_exponent[0], pw[0]);
    powers(beta, data->aero_max_exponent[1], pw[1]);
    powers(mach, data->aero_max_exponent[2], pw[2]);
    coefficients[0] = polynomial(&data->aero[motor_on ? 0 : 1], pw);
    for (k = 1; k < 6; ++k) {
        coefficients[k] = polynomial(&data->aero[k + 1], pw);
    }
}

static double mach_polynomial(int n, const double *coefficients, const int *exponents, const double *mpow)
{
    double sum = 0.0;
    int t;
    for (t = 0; t < n; ++t) {
        double term = exponents[t] > 0 ? coefficients[t] * mpow[exponents[t]] : coefficients[t];
        sum = t == 0 ? term : sum + term;
    }
    return sum;
}

void fv_vehicle_lift_slope_and_margin(const fv_vehicle_data *data, double mach, double *cn_alpha, double *margin)
{
    double mpow[32];
    double cm_alpha;
    powers(mach, data->max_lift_exponent, mpow);
    *cn_alpha = mach_polynomial(data->n_cn_alpha, data->cn_alpha_coefficients, data->cn_alpha_exponents, mpow);
    cm_alpha = mach_polynomial(data->n_cm_alpha, data->cm_alpha_coefficients, data->cm_alpha_exponents, mpow);
    *margin = *cn_alpha != 0.0 ? -cm_alpha / *cn_alpha : NAN;
}

void fv_vehicle_lift_part_weights(const fv_vehicle_model *model, double mach, double *weights)
{
    const fv_vehicle_data *data = model->data;
    double cn_alpha, static_margin, cp_station, free_total, free_moment, w2;
    int k;
    fv_vehicle_lift_slope_and_margin(data, mach, &cn_alpha, &static_margin);
    cp_station = data->cg + static_margin * data->diameter;
    free_total = cn_alpha * (1.0 - model->fixed_fraction_sum);
    free_moment = cn_alpha * (cp_station - model->fixed_centroid_moment);
    w2 = (free_moment - free_total * model->centroid_1) / (model->centroid_2 - model->centroid_1);
    for (k = 0; k < data->n_parts; ++k) {
        weights[k] = isnan(data->part_fixed[k]) ? 0.0 : data->part_fixed[k] * cn_alpha;
    }
    weights[model->free_0] = free_total - w2;
    weights[model->free_1] = w2;
}

/* ------------------------------------------------------------------ modes at a station (structure.py) */
static void locate(const fv_vehicle_data *data, double s, int *element, double *xi)
{
    /* _Mesh.locate: searchsorted(nodes, s, side="right") - 1, clipped; xi clipped to [0, 1] */
    int lo = 0, hi = data->n_elements + 1; /* first node > s */
    int e;
    double x;
    while (lo < hi) {
        int mid = lo + (hi - lo) / 2;
        if (data->nodes[mid] <= s) {
            lo = mid + 1;
        } else {
            hi = mid;
        }
    }
    e = lo - 1;
    if (e < 0) e = 0;
    if (e > data->n_elements - 1) e = data->n_elements - 1;
    x = (s - data->nodes[e]) / (data->nodes[e + 1] - data->nodes[e]);
    if (x < 0.0) x = 0.0;
    if (x > 1.0) x = 1.0;
    *element = e;
    *xi = x;
}

void fv_vehicle_element_bending(const fv_vehicle_data *data, int e, double xi, int n, double *phi, double *dphi)
{
    int i, a;
    const int n_dof = 2 * (data->n_elements + 1);
    const double h = data->nodes[e + 1] - data->nodes[e];
    const double xi2 = xi * xi, xi3 = xi * xi * xi;
    double values[4], slopes[4];
    /* structure._hermite */
    values[0] = 1 - 3 * xi2 + 2 * xi3;
    values[1] = h * (xi - 2 * xi2 + xi3);
    values[2] = 3 * xi2 - 2 * xi3;
    values[3] = h * (xi3 - xi2);
    slopes[0] = (6 * xi2 - 6 * xi) / h;
    slopes[1] = 1 - 4 * xi + 3 * xi2;
    slopes[2] = (6 * xi - 6 * xi2) / h;
    slopes[3] = 3 * xi2 - 2 * xi;
    for (i = 0; i < n; ++i) {
        const double *dofs = data->bending_dofs + (size_t)i * n_dof + 2 * e;
        double p = 0.0, d = 0.0;
        for (a = 0; a < 4; ++a) {
            p += values[a] * dofs[a];
            d += slopes[a] * dofs[a];
        }
        phi[i] = p;
        dphi[i] = d;
    }
}

static void station_modes(const fv_vehicle_data *data, double s, int n, int nt, double *phi, double *dphi,
                          double *theta)
{
    int e, i;
    double xi;
    if (s < 0.0) s = 0.0;
    if (s > data->length) s = data->length;
    locate(data, s, &e, &xi);
    fv_vehicle_element_bending(data, e, xi, n, phi, dphi);
    for (i = 0; i < nt; ++i) {
        const double *dofs = data->torsion_dofs + (size_t)i * (data->n_elements + 1);
        theta[i] = dofs[e] * (1.0 - xi) + dofs[e + 1] * xi;
    }
}

/* ------------------------------------------------------------------ assembly (_init_term_matrices) */
#define TM(k, r, c) model->term_matrices[((size_t)(k) * model->n_out + (size_t)(r)) * model->n_y + (size_t)(c)]

static void add_block(fv_vehicle_model *model, int k, int row0, int col0, int n, const double *values, int stride,
                      const double *row_scale, double sign)
{
    /* matrix[rows, cols] += sign * row_scale[i] * values[i][j] (values NULL: identity) */
    int i, j;
    for (i = 0; i < n; ++i) {
        for (j = 0; j < n; ++j) {
            double v = values == NULL ? (i == j ? 1.0 : 0.0) : values[i * stride + j];
            double scaled = row_scale == NULL ? sign * v : (sign * row_scale[i]) * v;
            if (values == NULL && i != j) {
                continue;
            }
            TM(k, row0 + i, col0 + j) += scaled;
        }
    }
}

static void follower_term(fv_vehicle_model *model, int k, double station, const double *phi_s, const double *dphi_s,
                          const double *geometric, int follower, int with_geometric, const double *inv_mass)
{
    const int n = model->n, nt = model->nt, nb = model->data->nb;
    const int r_fy = 2 * n + nt, r_fz = r_fy + 1, r_my = r_fy + 2, r_mz = r_fy + 3;
    double coupling[FV_VEHICLE_MAX_BENDING * FV_VEHICLE_MAX_BENDING];
    double x_s;
    int i, j;
    if (n == 0) {
        return;
    }
    x_s = model->data->cg - station;
    memset(coupling, 0, sizeof coupling);
    if (follower) {
        for (i = 0; i < n; ++i) {
            for (j = 0; j < n; ++j) {
                coupling[i * n + j] += phi_s[i] * dphi_s[j];
            }
            TM(k, r_fz, i) = -dphi_s[i];
            TM(k, r_fy, 2 * n + i) = -dphi_s[i];
            TM(k, r_my, i) = phi_s[i] + x_s * dphi_s[i];
            TM(k, r_mz, 2 * n + i) = -(phi_s[i] + x_s * dphi_s[i]);
        }
    }
    if (with_geometric) {
        for (i = 0; i < n; ++i) {
            for (j = 0; j < n; ++j) {
                coupling[i * n + j] += geometric[i * nb + j];
            }
        }
    }
    add_block(model, k, 0, 0, n, coupling, n, inv_mass, -1.0);
    add_block(model, k, n, 2 * n, n, coupling, n, inv_mass, -1.0);
}

int fv_vehicle_model_setup(fv_vehicle_model *model, const fv_vehicle_data *data, const fv_vehicle_options *options,
                           char *error, size_t error_size)
{
    int n = options->n, nt = options->nt;
    const int nb = data->nb, np = data->n_parts;
    double omega[FV_VEHICLE_MAX_BENDING], psi[FV_VEHICLE_MAX_TORSION], inv_mass[FV_VEHICLE_MAX_BENDING];
    double mu = options->bending_damping, nu = options->torsion_damping, root = sqrt(options->stiffness_scale);
    int i, j, k, p, n_free = 0, r_fy, r_fz, r_my, r_mz, c_alpha, c_beta, c_q, c_r, c_one;
    int n_rows_total = 0, n_entries = 0;
    if (n < 0 || n > nb || nt < 0 || nt > data->nt) {
        (void)snprintf(error, error_size, "the data carries %d + %d modes, the options ask for %d + %d", nb, data->nt,
                       n, nt);
        return -1;
    }
    if (!(options->imu_station >= 0.0 && options->imu_station <= data->length)) {
        (void)snprintf(error, error_size, "imu_station outside the body");
        return -1;
    }
    memset(model, 0, sizeof *model);
    model->data = data;
    model->options = *options;
    model->n = n;
    model->nt = nt;
    model->n_el = 4 * n + 2 * nt;
    model->size = 13 + model->n_el;
    model->n_out = 2 * n + nt + 4;
    model->n_y = 4 * n + 2 * nt + 5;
    model->n_rows = model->n_el + 4;
    model->n_terms = 1 + 2 * np + 2 + 6 + 1;
    model->thrust_term = 1 + 2 * np;
    /* lift parts (_init_lift_parts) */
    model->fixed_fraction_sum = 0.0;
    model->fixed_centroid_moment = 0.0;
    for (p = 0; p < np; ++p) {
        if (isnan(data->part_fixed[p])) {
            if (n_free == 0) model->free_0 = p; else model->free_1 = p;
            n_free++;
        } else {
            model->fixed_fraction_sum += data->part_fixed[p];
            model->fixed_centroid_moment += data->part_fixed[p] * data->part_centroid[p];
        }
    }
    if (n_free != 2) {
        (void)snprintf(error, error_size, "lift_parts: exactly two parts need a free weight, found %d", n_free);
        return -1;
    }
    model->centroid_1 = data->part_centroid[model->free_0];
    model->centroid_2 = data->part_centroid[model->free_1];

    for (i = 0; i < n; ++i) {
        omega[i] = data->bending_omega[i] * root;
        inv_mass[i] = 1.0 / data->bending_mass[i];
    }
    for (j = 0; j < nt; ++j) {
        psi[j] = data->torsion_omega[j] * root;
    }
    r_fy = 2 * n + nt; r_fz = r_fy + 1; r_my = r_fy + 2; r_mz = r_fy + 3;
    c_alpha = 4 * n + 2 * nt; c_beta = c_alpha + 1; c_q = c_alpha + 2; c_r = c_alpha + 3; c_one = c_alpha + 4;

    /* 0: structure: -omega^2 (zeta), -2 mu omega (zeta_d), likewise eta, torsion */
    for (i = 0; i < n; ++i) {
        TM(0, i, i) += -(omega[i] * omega[i]);
        TM(0, i, n + i) += -(2.0 * mu * omega[i]);
        TM(0, n + i, 2 * n + i) += -(omega[i] * omega[i]);
        TM(0, n + i, 3 * n + i) += -(2.0 * mu * omega[i]);
    }
    for (j = 0; j < nt; ++j) {
        TM(0, 2 * n + j, 4 * n + j) += -(psi[j] * psi[j]);
        TM(0, 2 * n + j, 4 * n + nt + j) += -(2.0 * nu * psi[j]);
    }
    /* lift parts: stiffness terms (coefficient qbar S w_p) */
    for (p = 0; p < np; ++p) {
        const int t = 1 + p;
        const double *A = data->part_phi_dphi + (size_t)p * nb * nb;
        const double *b = data->part_phi + (size_t)p * nb;
        const double *dphi = data->part_dphi + (size_t)p * nb;
        const double *x_dphi = data->part_x_dphi + (size_t)p * nb;
        add_block(model, t, 0, 0, n, A, nb, inv_mass, -1.0);
        add_block(model, t, n, 2 * n, n, A, nb, inv_mass, -1.0);
        for (i = 0; i < n; ++i) {
            TM(t, i, c_alpha) = -inv_mass[i] * b[i];
            TM(t, n + i, c_beta) = -inv_mass[i] * b[i];
            TM(t, r_fz, i) = -dphi[i];
            TM(t, r_fy, 2 * n + i) = -dphi[i];
            TM(t, r_my, i) = x_dphi[i];
            TM(t, r_mz, 2 * n + i) = -x_dphi[i];
        }
    }
    /* lift parts: rate terms (coefficient qbar S w_p / V) */
    for (p = 0; p < np; ++p) {
        const int t = 1 + np + p;
        const double *B = data->part_phi_phi + (size_t)p * nb * nb;
        const double *phi = data->part_phi + (size_t)p * nb;
        const double *x_phi = data->part_x_phi + (size_t)p * nb;
        add_block(model, t, 0, n, n, B, nb, inv_mass, -1.0);
        add_block(model, t, n, 3 * n, n, B, nb, inv_mass, -1.0);
        for (i = 0; i < n; ++i) {
            TM(t, i, c_q) = inv_mass[i] * x_phi[i];
            TM(t, n + i, c_r) = -inv_mass[i] * x_phi[i];
            TM(t, r_fz, n + i) = -phi[i];
            TM(t, r_my, n + i) = x_phi[i];
            TM(t, r_fy, 3 * n + i) = -phi[i];
            TM(t, r_mz, 3 * n + i) = -x_phi[i];
        }
        TM(t, r_fz, c_q) = data->part_x[p];
        TM(t, r_my, c_q) = -data->part_xx[p];
        TM(t, r_fy, c_r) = -data->part_x[p];
        TM(t, r_mz, c_r) = -data->part_xx[p];
    }
    /* follower forces: thrust (coefficient T), axial aerodynamic force (coefficient Fx) */
    follower_term(model, 1 + 2 * np, data->nozzle_station, data->nozzle_phi, data->nozzle_dphi,
                  data->nozzle_geometric, 1, options->geometric_stiffness, inv_mass);
    follower_term(model, 2 + 2 * np, data->axial_station, data->axial_phi, data->axial_dphi, data->axial_geometric,
                  options->axial_force_follower, options->geometric_stiffness, inv_mass);
    /* gyroscopic coupling: p, p^2+q^2, p^2+r^2, qr+p_dot, qr-p_dot, p^2+(q^2+r^2)/2 */
    k = 3 + 2 * np;
    add_block(model, k, 0, 3 * n, n, NULL, 0, NULL, -2.0);
    add_block(model, k, n, n, n, NULL, 0, NULL, 2.0);
    add_block(model, k + 1, 0, 0, n, NULL, 0, NULL, 1.0);
    add_block(model, k + 2, n, 2 * n, n, NULL, 0, NULL, 1.0);
    add_block(model, k + 3, 0, 2 * n, n, NULL, 0, NULL, -1.0);
    add_block(model, k + 4, n, 0, n, NULL, 0, NULL, -1.0);
    add_block(model, k + 5, 2 * n, 4 * n, nt, NULL, 0, NULL, 1.0);
    /* torsion forcing: the roll moment at the fins (coefficient Mx) */
    for (j = 0; j < nt; ++j) {
        model->theta_fin[j] = data->theta_fin[j];
        model->theta_nose[j] = data->theta_nose[j];
        TM(k + 6, 2 * n + j, c_one) = data->theta_fin[j] / data->torsion_inertia[j];
    }

    /* the placed sparse stack */
    {
        int placed_row[FV_VEHICLE_MAX_ROWS];
        double row[FV_VEHICLE_MAX_Y];
        int r, pr, c;
        /* unplaced row -> placed row */
        for (i = 0; i < n; ++i) {
            placed_row[i] = n + i;
            placed_row[n + i] = 3 * n + i;
        }
        for (j = 0; j < nt; ++j) {
            placed_row[2 * n + j] = 4 * n + nt + j;
        }
        for (i = 0; i < 4; ++i) {
            placed_row[2 * n + nt + i] = model->n_el + i;
        }
        for (k = 0; k < model->n_terms; ++k) {
            model->term_row_start[k] = n_rows_total;
            for (pr = 0; pr < model->n_rows; ++pr) {
                int found = -1, count = 0;
                for (r = 0; r < model->n_out; ++r) {
                    if (placed_row[r] == pr) {
                        found = r;
                    }
                }
                for (c = 0; c < model->n_y; ++c) {
                    row[c] = found >= 0 ? TM(k, found, c) : 0.0;
                }
                if (k == 0) { /* the kinematic identities zeta_d = d(zeta)/dt, ... */
                    if (pr < n) row[n + pr] = 1.0;
                    if (pr >= 2 * n && pr < 3 * n) row[3 * n + (pr - 2 * n)] = 1.0;
                    if (pr >= 4 * n && pr < 4 * n + nt) row[4 * n + nt + (pr - 4 * n)] = 1.0;
                }
                for (c = 0; c < model->n_y; ++c) {
                    if (row[c] != 0.0) {
                        count++;
                    }
                }
                if (count == 0) {
                    continue;
                }
                model->rows[n_rows_total].row = pr;
                model->rows[n_rows_total].first = n_entries;
                model->rows[n_rows_total].last = n_entries + count;
                for (c = 0; c < model->n_y; ++c) {
                    if (row[c] != 0.0) {
                        model->cols[n_entries] = c;
                        model->values[n_entries] = row[c];
                        n_entries++;
                    }
                }
                n_rows_total++;
            }
        }
        model->term_row_start[model->n_terms] = n_rows_total;
        for (i = 0; i < 4; ++i) {
            for (c = 0; c < model->n_y; ++c) {
                model->thrust_rows[i][c] = TM(model->thrust_term, 2 * n + nt + i, c);
            }
        }
    }
    /* fins and sensors (_init_fins_and_sensors) */
    for (i = 0; i < n; ++i) {
        model->phi_nose[i] = data->phi_nose[i];
        model->fin_modal_gain[i] = data->phi_fin[i] / data->bending_mass[i];
    }
    model->fin_arm = data->cg - data->fin_station;
    model->imu_arm = data->cg - options->imu_station;
    station_modes(data, options->imu_station, n, nt, model->phi_imu, model->dphi_imu, model->theta_imu);
    /* thrust misalignment and CG offset (_init_misalignment) */
    {
        const double tan_pitch = tan(options->thrust_misalignment_pitch), tan_yaw = tan(options->thrust_misalignment_yaw);
        const double norm = sqrt(1.0 + tan_pitch * tan_pitch + tan_yaw * tan_yaw);
        const double radius = 0.5 * data->diameter;
        model->thrust_direction[0] = 1.0 / norm;
        model->thrust_direction[1] = tan_yaw / norm;
        model->thrust_direction[2] = tan_pitch / norm;
        model->thrust_misaligned = tan_pitch != 0.0 || tan_yaw != 0.0;
        model->nozzle_arm = data->cg - data->nozzle_station;
        for (i = 0; i < n; ++i) {
            model->nozzle_modal_gain[i] = data->nozzle_phi[i] / data->bending_mass[i];
        }
        if (!(fabs(options->cg_offset_y) <= radius && fabs(options->cg_offset_z) <= radius)) {
            (void)snprintf(error, error_size, "cg offset outside the body");
            return -1;
        }
        if (!(fabs(options->thrust_misalignment_pitch) <= 0.2 && fabs(options->thrust_misalignment_yaw) <= 0.2)) {
            (void)snprintf(error, error_size, "thrust misalignment beyond 0.2 rad");
            return -1;
        }
        model->cg_offset[0] = options->cg_offset_y;
        model->cg_offset[1] = options->cg_offset_z;
        model->has_cg_offset = options->cg_offset_y != 0.0 || options->cg_offset_z != 0.0;
    }
    return 0;
}

/* ------------------------------------------------------------------ evaluation */
void fv_vehicle_air_data(const double *x, const fv_vehicle_inputs *inputs, double *air)
{
    const double a = x[6], b = x[7], c = x[8], d = x[9];
    const double vn = x[3] - inputs->wind_north, ve = x[4] - inputs->wind_east, vd = x[5] - inputs->wind_down;
    const double u = (a * a + b * b - c * c - d * d) * vn + 2.0 * (a * d + b * c) * ve + 2.0 * (b * d - a * c) * vd;
    const double v = 2.0 * (b * c - a * d) * vn + (a * a - b * b + c * c - d * d) * ve + 2.0 * (a * b + c * d) * vd;
    const double w = 2.0 * (a * c + b * d) * vn + 2.0 * (c * d - a * b) * ve + (a * a - b * b - c * c + d * d) * vd;
    const double speed = sqrt(u * u + v * v + w * w);
    air[0] = u;
    air[1] = v;
    air[2] = w;
    air[3] = speed;
    air[4] = atan2(w, u);
    air[5] = speed > 0.0 ? asin(v / speed) : 0.0;
    air[6] = speed / inputs->speed_of_sound;
    air[7] = 0.5 * inputs->air_density * speed * speed;
}

typedef struct {
    double air[8];
    double forces[3], moments[3];
    double p_dot, fx_aero;
    double out[FV_VEHICLE_MAX_ROWS];
    double y[FV_VEHICLE_MAX_Y];
} loads;

static void compute_loads(const fv_vehicle_model *model, const double *x, const fv_vehicle_inputs *inputs, loads *L)
{
    const fv_vehicle_data *data = model->data;
    const int n = model->n, nt = model->nt, n_el = model->n_el, np = data->n_parts;
    double coefficients[6], c[FV_VEHICLE_MAX_TERMS], weights[FV_VEHICLE_MAX_PARTS];
    double alpha, beta, speed, mach, qbar, qs, qsd, twist_rate_fin = 0.0, inv_speed, roll_damping, mx, qr;
    double d_fy, d_fz, d_my, d_mz, fin_fy = 0.0, fin_fz = 0.0, fin_mx = 0.0, thrust_axial, fx;
    const double p = x[10], q = x[11], r = x[12];
    int fins, k, i;

    fv_vehicle_air_data(x, inputs, L->air);
    alpha = L->air[4];
    beta = L->air[5];
    speed = L->air[3];
    mach = L->air[6];
    qbar = L->air[7];
    fv_vehicle_coefficients(data, alpha, beta, mach, inputs->motor_on, coefficients);
    qs = qbar * data->area;
    qsd = qs * data->diameter;
    L->fx_aero = -qs * coefficients[0];
    for (k = 0; k < nt; ++k) {
        twist_rate_fin += model->theta_fin[k] * x[13 + 4 * n + nt + k];
    }
    inv_speed = 1.0 / speed;
    roll_damping = qsd * data->clp * (p + twist_rate_fin) * data->diameter * 0.5 * inv_speed;
    mx = qsd * coefficients[3] + roll_damping;
    fins = inputs->fin_pitch != 0.0 || inputs->fin_yaw != 0.0 || inputs->fin_roll != 0.0;
    if (fins) { /* fin_loads */
        double qs_fin = qbar * data->area;
        fin_fy = qs_fin * data->fin_cy_delta * inputs->fin_yaw;
        fin_fz = -qs_fin * data->fin_cn_delta * inputs->fin_pitch;
        fin_mx = qs_fin * data->diameter * data->fin_cl_delta * inputs->fin_roll;
        mx += fin_mx;
    }
    L->p_dot = mx / data->inertia_roll;
    fv_vehicle_lift_part_weights(model, mach, weights);
    qr = q * r;
    c[0] = 1.0;
    for (k = 0; k < np; ++k) {
        c[1 + k] = qs * weights[k];
        c[1 + np + k] = qs * weights[k] * inv_speed;
    }
    k = 1 + 2 * np;
    thrust_axial = inputs->thrust * model->thrust_direction[0];
    c[k++] = thrust_axial;
    c[k++] = L->fx_aero;
    c[k++] = p;
    c[k++] = p * p + q * q;
    c[k++] = p * p + r * r;
    c[k++] = qr + L->p_dot;
    c[k++] = qr - L->p_dot;
    c[k++] = p * p + 0.5 * (q * q + r * r);
    c[k++] = mx;
    for (i = 0; i < n_el; ++i) {
        L->y[i] = x[13 + i];
    }
    L->y[n_el] = alpha;
    L->y[n_el + 1] = beta;
    L->y[n_el + 2] = q;
    L->y[n_el + 3] = r;
    L->y[n_el + 4] = 1.0;
    for (i = 0; i < model->n_rows; ++i) {
        L->out[i] = 0.0;
    }
    for (k = 0; k < model->n_terms; ++k) { /* out = c @ (stack @ y), over the non-zero entries */
        const double ck = c[k];
        const fv_sparse_row *row = model->rows + model->term_row_start[k];
        const fv_sparse_row *const end = model->rows + model->term_row_start[k + 1];
        for (; row < end; ++row) {
            double s = 0.0;
            int e;
            for (e = row->first; e < row->last; ++e) {
                s += model->values[e] * L->y[model->cols[e]];
            }
            L->out[row->row] += ck * s;
        }
    }
    d_fy = L->out[n_el];
    d_fz = L->out[n_el + 1];
    d_my = L->out[n_el + 2];
    d_mz = L->out[n_el + 3];
    if (fins) { /* the fin force at its station: rigid body (moment arm x(s_fin)) and modes */
        d_fy += fin_fy;
        d_fz += fin_fz;
        d_my -= model->fin_arm * fin_fz;
        d_mz += model->fin_arm * fin_fy;
        for (i = 0; i < n; ++i) {
            L->out[n + i] += fin_fz * model->fin_modal_gain[i];
            L->out[3 * n + i] += fin_fy * model->fin_modal_gain[i];
        }
    }
    if (model->thrust_misaligned) { /* the thrust's lateral components at the nozzle: rigid body and modes */
        const double thrust_fy = inputs->thrust * model->thrust_direction[1];
        const double thrust_fz = inputs->thrust * model->thrust_direction[2];
        d_fy += thrust_fy;
        d_fz += thrust_fz;
        d_my -= model->nozzle_arm * thrust_fz;
        d_mz += model->nozzle_arm * thrust_fy;
        for (i = 0; i < n; ++i) {
            L->out[n + i] += thrust_fz * model->nozzle_modal_gain[i];
            L->out[3 * n + i] += thrust_fy * model->nozzle_modal_gain[i];
        }
    }
    fx = thrust_axial + L->fx_aero;
    if (model->has_cg_offset) { /* the axial loads act on the body axis, (-y_cg, -z_cg) from the CG */
        d_my -= model->cg_offset[1] * fx;
        d_mz += model->cg_offset[0] * fx;
    }
    L->forces[0] = fx;
    L->forces[1] = qs * coefficients[1] + d_fy;
    L->forces[2] = -qs * coefficients[2] + d_fz;
    L->moments[0] = mx;
    L->moments[1] = qsd * coefficients[4] + d_my;
    L->moments[2] = qsd * coefficients[5] + d_mz;
}

static void derivative_of(const fv_vehicle_model *model, const double *x, const loads *L, double *derivative)
{
    const fv_vehicle_data *data = model->data;
    const double a = x[6], b = x[7], c = x[8], d = x[9], p = x[10], q = x[11], r = x[12];
    const double fx = L->forces[0], fy = L->forces[1], fz = L->forces[2], my = L->moments[1], mz = L->moments[2];
    const double inv_m = 1.0 / data->mass;
    const double inertia = data->inertia_pitch, delta_inertia = data->inertia_roll - data->inertia_pitch;
    double an, ae, ad;
    int i;
    an = ((a * a + b * b - c * c - d * d) * fx + 2.0 * (b * c - a * d) * fy + 2.0 * (a * c + b * d) * fz) * inv_m;
    ae = (2.0 * (a * d + b * c) * fx + (a * a - b * b + c * c - d * d) * fy + 2.0 * (c * d - a * b) * fz) * inv_m;
    ad = (2.0 * (b * d - a * c) * fx + 2.0 * (a * b + c * d) * fy + (a * a - b * b - c * c + d * d) * fz) * inv_m;
    ad += data->gravity;
    derivative[0] = x[3];
    derivative[1] = x[4];
    derivative[2] = x[5];
    derivative[3] = an;
    derivative[4] = ae;
    derivative[5] = ad;
    derivative[6] = -0.5 * (b * p + c * q + d * r);
    derivative[7] = 0.5 * (a * p + c * r - d * q);
    derivative[8] = 0.5 * (a * q - b * r + d * p);
    derivative[9] = 0.5 * (a * r + b * q - c * p);
    derivative[10] = L->p_dot;
    derivative[11] = (my - delta_inertia * p * r) / inertia;
    derivative[12] = (mz + delta_inertia * p * q) / inertia;
    for (i = 0; i < model->n_el; ++i) {
        derivative[13 + i] = L->out[i];
    }
}

void fv_vehicle_rhs(const fv_vehicle_model *model, const double *state, const fv_vehicle_inputs *inputs,
                    double *derivative)
{
    loads L;
    compute_loads(model, state, inputs, &L);
    derivative_of(model, state, &L, derivative);
}

void fv_vehicle_rhs_burning(const fv_vehicle_model *model, const double *state, const fv_vehicle_inputs *inputs,
                            const fv_vehicle_burn *burn, double *derivative)
{
    /* propellant.VariableMassModel._terms: jet damping m_dot l_n^2 - dI/dt on q and r, the exhaust's
       Coriolis force 2 m_dot omega x (x_n, 0, 0), the CG moving in the body 2 m_dot ds_cg/dt, and the
       roll inertia's rate in p_dot (and the modes' gyroscopic terms that hold p_dot) */
    loads L;
    const double rate = burn->rate;
    compute_loads(model, state, inputs, &L);
    if (rate != 0.0) {
        const int n = model->n;
        const double m_dot = -burn->propellant_mass * rate;
        const double p = state[10], q = state[11], r = state[12];
        const double l_n = model->data->nozzle_station - burn->cg_station, x_n = -l_n;
        const double jet = m_dot * l_n * l_n - burn->d_inertia_df * rate;
        const double cg_rate = burn->d_cg_df * rate;
        const double delta_p_dot = -burn->d_roll_df * rate * p / burn->inertia_roll;
        int i;
        L.forces[0] = L.forces[0] + 2.0 * m_dot * cg_rate;
        L.forces[1] = L.forces[1] + 2.0 * m_dot * r * x_n;
        L.forces[2] = L.forces[2] - 2.0 * m_dot * q * x_n;
        L.moments[1] = L.moments[1] + jet * q;
        L.moments[2] = L.moments[2] + jet * r;
        if (delta_p_dot != 0.0) {
            for (i = 0; i < n; ++i) {
                L.out[n + i] -= delta_p_dot * state[13 + 2 * n + i];
                L.out[3 * n + i] += delta_p_dot * state[13 + i];
            }
            L.p_dot += delta_p_dot;
        }
    }
    derivative_of(model, state, &L, derivative);
}

void fv_vehicle_step(const fv_vehicle_model *model, double *y, double h, const fv_vehicle_inputs *inputs)
{
    /* integrate.rk4_step, then renormalize_quaternion */
    double k1[FV_VEHICLE_MAX_STATE], k2[FV_VEHICLE_MAX_STATE], k3[FV_VEHICLE_MAX_STATE], k4[FV_VEHICLE_MAX_STATE];
    double stage[FV_VEHICLE_MAX_STATE] = {0.0};
    const double half = 0.5 * h, sixth = h / 6.0;
    const int size = model->size;
    double norm;
    int i;
    fv_vehicle_rhs(model, y, inputs, k1);
    for (i = 0; i < size; ++i) stage[i] = y[i] + half * k1[i];
    fv_vehicle_rhs(model, stage, inputs, k2);
    for (i = 0; i < size; ++i) stage[i] = y[i] + half * k2[i];
    fv_vehicle_rhs(model, stage, inputs, k3);
    for (i = 0; i < size; ++i) stage[i] = y[i] + h * k3[i];
    fv_vehicle_rhs(model, stage, inputs, k4);
    for (i = 0; i < size; ++i) {
        y[i] = y[i] + sixth * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
    }
    norm = sqrt(y[6] * y[6] + y[7] * y[7] + y[8] * y[8] + y[9] * y[9]);
    for (i = 6; i < 10; ++i) {
        y[i] /= norm;
    }
}

void fv_vehicle_steps(const fv_vehicle_model *model, double *state, double h, int n_steps,
                      const fv_vehicle_inputs *inputs)
{
    int k;
    for (k = 0; k < n_steps; ++k) {
        fv_vehicle_step(model, state, h, inputs);
    }
}

void fv_vehicle_imu_rates(const fv_vehicle_model *model, const double *state, double *rates)
{
    const int n = model->n, nt = model->nt;
    double p = state[10], q = state[11], r = state[12], sum;
    int i;
    if (n) {
        sum = 0.0;
        for (i = 0; i < n; ++i) sum += model->dphi_imu[i] * state[13 + n + i];
        q += sum;
        sum = 0.0;
        for (i = 0; i < n; ++i) sum += model->dphi_imu[i] * state[13 + 3 * n + i];
        r -= sum;
    }
    if (nt) {
        sum = 0.0;
        for (i = 0; i < nt; ++i) sum += model->theta_imu[i] * state[13 + 4 * n + nt + i];
        p += sum;
    }
    rates[0] = p;
    rates[1] = q;
    rates[2] = r;
}

static double dot(const double *a, const double *b, int n)
{
    double sum = 0.0;
    int i;
    for (i = 0; i < n; ++i) sum += a[i] * b[i];
    return sum;
}

void fv_vehicle_path_angles(const double *x, double *angles)
{
    /* velocity_angles(v_north, v_east, v_down) = (atan2(-v_down, hypot(v_north, v_east)),
       atan2(v_east, v_north)): state only, no input */
    angles[0] = atan2(-x[5], hypot(x[3], x[4]));
    angles[1] = atan2(x[4], x[3]);
}

void fv_vehicle_outputs(const fv_vehicle_model *model, const double *x, const fv_vehicle_inputs *inputs,
                        double *o)
{
    const int n = model->n, nt = model->nt;
    loads L;
    double derivative[FV_VEHICLE_MAX_STATE], thrust_inc[4], cn_alpha, margin, rates[3], sin_pitch;
    const double a = x[6], b = x[7], c = x[8], d = x[9], p = x[10], q = x[11], r = x[12];
    const double inv_m = 1.0 / model->data->mass, arm = model->imu_arm;
    int i;
    compute_loads(model, x, inputs, &L);
    derivative_of(model, x, &L, derivative);
    o[0] = x[0];
    o[1] = x[1];
    o[2] = -x[2];
    o[3] = x[3];
    o[4] = x[4];
    o[5] = x[5];
    o[6] = L.air[0];
    o[7] = L.air[1];
    o[8] = L.air[2];
    o[9] = p;
    o[10] = q;
    o[11] = r;
    o[12] = a;
    o[13] = b;
    o[14] = c;
    o[15] = d;
    /* quaternion.to_euler_321: yaw, pitch, roll */
    sin_pitch = -2.0 * (b * d - a * c);
    sin_pitch = sin_pitch < 1.0 ? sin_pitch : 1.0;
    sin_pitch = sin_pitch > -1.0 ? sin_pitch : -1.0;
    o[16] = atan2(2.0 * (c * d + a * b), a * a - b * b - c * c + d * d);
    o[17] = asin(sin_pitch);
    o[18] = atan2(2.0 * (b * c + a * d), a * a + b * b - c * c - d * d);
    o[19] = L.air[4];
    o[20] = L.air[5];
    o[21] = L.air[6];
    o[22] = L.air[7];
    o[23] = L.air[3];
    o[24] = n ? dot(model->phi_nose, x + 13 + 2 * n, n) : 0.0;
    o[25] = n ? dot(model->phi_nose, x + 13, n) : 0.0;
    o[26] = nt ? dot(model->theta_nose, x + 13 + 4 * n, nt) : 0.0;
    fv_vehicle_lift_slope_and_margin(model->data, L.air[6], &cn_alpha, &margin);
    o[27] = margin;
    { /* FlexibleVehicleModel.thrust_loads */
        const double axial = inputs->thrust * model->thrust_direction[0];
        for (i = 0; i < 4; ++i) {
            thrust_inc[i] = axial * dot(model->thrust_rows[i], L.y, model->n_y);
        }
        if (model->thrust_misaligned) {
            const double lateral_y = inputs->thrust * model->thrust_direction[1];
            const double lateral_z = inputs->thrust * model->thrust_direction[2];
            thrust_inc[0] += lateral_y;
            thrust_inc[1] += lateral_z;
            thrust_inc[2] -= model->nozzle_arm * lateral_z;
            thrust_inc[3] += model->nozzle_arm * lateral_y;
        }
        if (model->has_cg_offset) {
            thrust_inc[2] -= model->cg_offset[1] * axial;
            thrust_inc[3] += model->cg_offset[0] * axial;
        }
    }
    o[28] = L.fx_aero;
    o[29] = L.forces[1] - thrust_inc[0];
    o[30] = L.forces[2] - thrust_inc[1];
    o[31] = L.moments[0];
    o[32] = L.moments[1] - thrust_inc[2];
    o[33] = L.moments[2] - thrust_inc[3];
    fv_vehicle_imu_rates(model, x, rates);
    o[34] = rates[0];
    o[35] = rates[1];
    o[36] = rates[2];
    o[37] = L.forces[0] * inv_m - (q * q + r * r) * arm;
    o[38] = L.forces[1] * inv_m + (derivative[12] + p * q) * arm;
    o[39] = L.forces[2] * inv_m + (p * r - derivative[11]) * arm;
    if (n) {
        o[38] += dot(model->phi_imu, derivative + 13 + 3 * n, n);
        o[39] += dot(model->phi_imu, derivative + 13 + n, n);
    }
}

/* ------------------------------------------------------------------ initial state (quaternion.py) */
static void quaternion_product(const double *l, const double *r, double *out)
{
    out[0] = l[0] * r[0] - l[1] * r[1] - l[2] * r[2] - l[3] * r[3];
    out[1] = l[0] * r[1] + l[1] * r[0] + l[2] * r[3] - l[3] * r[2];
    out[2] = l[0] * r[2] - l[1] * r[3] + l[2] * r[0] + l[3] * r[1];
    out[3] = l[0] * r[3] + l[1] * r[2] - l[2] * r[1] + l[3] * r[0];
}

void fv_vehicle_initial_state(const fv_vehicle_model *model, const fv_vehicle_conditions *ic, double speed_of_sound,
                              double *state)
{
    const double speed = ic->mach * speed_of_sound, gamma = ic->flight_path_angle, chi = ic->heading;
    double cy = cos(0.5 * chi), sy = sin(0.5 * chi), cp = cos(0.5 * gamma), sp = sin(0.5 * gamma);
    double cr = cos(0.5 * ic->roll), sr = sin(0.5 * ic->roll);
    double velocity_axes[4], beta_rotation[4], alpha_rotation[4], wind_to_body[4], attitude[4], norm;
    int i;
    for (i = 0; i < model->size; ++i) {
        state[i] = 0.0;
    }
    state[0] = ic->north;
    state[1] = ic->east;
    state[2] = -ic->altitude;
    state[3] = speed * cos(gamma) * cos(chi) + 0.0;
    state[4] = speed * cos(gamma) * sin(chi) + 0.0;
    state[5] = -speed * sin(gamma) + 0.0;
    velocity_axes[0] = cr * cp * cy + sr * sp * sy;
    velocity_axes[1] = sr * cp * cy - cr * sp * sy;
    velocity_axes[2] = cr * sp * cy + sr * cp * sy;
    velocity_axes[3] = cr * cp * sy - sr * sp * cy;
    beta_rotation[0] = cos(-0.5 * ic->beta);
    beta_rotation[1] = 0.0;
    beta_rotation[2] = 0.0;
    beta_rotation[3] = sin(-0.5 * ic->beta);
    alpha_rotation[0] = cos(0.5 * ic->alpha);
    alpha_rotation[1] = 0.0;
    alpha_rotation[2] = sin(0.5 * ic->alpha);
    alpha_rotation[3] = 0.0;
    quaternion_product(beta_rotation, alpha_rotation, wind_to_body);
    quaternion_product(velocity_axes, wind_to_body, attitude);
    norm = sqrt(attitude[0] * attitude[0] + attitude[1] * attitude[1] + attitude[2] * attitude[2] +
                attitude[3] * attitude[3]);
    for (i = 0; i < 4; ++i) {
        state[6 + i] = attitude[i] / norm;
    }
    state[10] = ic->p;
    state[11] = ic->q;
    state[12] = ic->r;
}

/* ------------------------------------------------------------------ atmosphere and messages (the shared C parts) */
int fv_vehicle_us1976(double z, double offset, double *density, double *speed_of_sound)
{
    fv_atmosphere air;
    if (fv_us1976(z, offset, &air, NULL, 0) != 0) {
        return -1;
    }
    *density = air.density_kg_m3;
    *speed_of_sound = air.speed_of_sound_m_s;
    return 0;
}

void fv_vehicle_repr(char *buffer, size_t size, double value)
{
    fv_repr_double(value, buffer, size);
}

/* ------------------------------------------------------------------ binding helpers */
fv_vehicle_model *fv_vehicle_model_new(const unsigned char *bytes, size_t size, const fv_vehicle_options *options,
                                       char *error, size_t error_size)
{
    fv_vehicle_data *data = fv_vehicle_data_parse(bytes, size, error, error_size);
    fv_vehicle_model *model;
    if (data == NULL) {
        return NULL;
    }
    model = (fv_vehicle_model *)malloc(sizeof *model);
    if (model == NULL) {
        fv_vehicle_data_free(data);
        (void)snprintf(error, error_size, "out of memory");
        return NULL;
    }
    if (fv_vehicle_model_setup(model, data, options, error, error_size) != 0) {
        fv_vehicle_data_free(data);
        free(model);
        return NULL;
    }
    return model;
}

void fv_vehicle_model_free(fv_vehicle_model *model)
{
    if (model != NULL) {
        fv_vehicle_data_free((fv_vehicle_data *)model->data);
        free(model);
    }
}

int fv_vehicle_model_size(const fv_vehicle_model *model)
{
    return model->size;
}

int fv_vehicle_model_term_count(const fv_vehicle_model *model)
{
    return model->n_terms;
}

void fv_vehicle_model_term_matrices(const fv_vehicle_model *model, double *out)
{
    memcpy(out, model->term_matrices, sizeof(double) * (size_t)model->n_terms * model->n_out * model->n_y);
}

/* ------------------------------------------------------------------ for the internal loads (vehicle_loads.c) */
void fv_vehicle_load_quantities(const fv_vehicle_model *model, const double *state, const fv_vehicle_inputs *inputs,
                                double *derivative, double *forces, double *moments, double *air, double *fx_aero)
{
    loads L;
    int k;
    compute_loads(model, state, inputs, &L);
    derivative_of(model, state, &L, derivative);
    for (k = 0; k < 3; ++k) {
        forces[k] = L.forces[k];
        moments[k] = L.moments[k];
    }
    for (k = 0; k < 8; ++k) {
        air[k] = L.air[k];
    }
    *fx_aero = L.fx_aero;
}

void fv_vehicle_station_modes(const fv_vehicle_data *data, double s, int n, int nt, double *phi, double *dphi,
                              double *theta)
{
    station_modes(data, s, n, nt, phi, dphi, theta);
}
