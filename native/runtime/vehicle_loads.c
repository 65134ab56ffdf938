/*
 * vehicle_loads.c -- internal loads along the body by force summation (SPEC section 12), in C.
 *
 * This is flexvehicle.loads.LoadModel line for line, on the constants flexvehicle.runtime_data
 * exports (runtime_data.load_records: the Gauss rule, m(s) and i_x(s) per element, the lift-part
 * shapes): fv_vehicle_load_station_setup computes, for one cut station s, every integral over
 * [0, s) exactly as LoadModel.__init__ does (a 4-point Gauss rule on every piece between mesh
 * nodes and the cut, the Hermite bending and linear torsion shape functions of the modes, m(s),
 * i_x(s) and the lift-part densities g_p(s) at the points), and fv_vehicle_loads evaluates
 * LoadModel.loads: the distributed aerodynamic load (the rigid force and moment spread over the
 * lift parts, the elastic and rate strip increments), the d'Alembert load of the mass
 * distribution, the section roll inertia, and the point loads ahead of the cut (follower thrust
 * along its possibly misaligned direction, axial aerodynamic force, fin control forces and roll
 * moment, point lift parts), with the moments of the axial loads at their lateral offsets (the
 * lateral CG offset's included). The equality tests
 * (tests/test_runtime_loads.py) tie this file to loads.py.
 */
#include "vehicle.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

size_t fv_vehicle_load_station_size(void)
{
    return sizeof(fv_vehicle_load_station);
}

/* vehicle.LiftPart.density: unit integral on [start, end], zero outside (and for a point part) */
static double part_density(const fv_vehicle_data *data, int p, double s)
{
    const double start = data->part_start[p], end = data->part_end[p], length = end - start;
    double g;
    switch (data->part_shape[p]) {
    case 1: g = 2.0 * (s - start) / (length * length); break;
    case 2: g = 2.0 * (end - s) / (length * length); break;
    case 0: g = 1.0 / length; break;
    default: return 0.0;
    }
    return (s >= start && s <= end) ? g : 0.0;
}

int fv_vehicle_load_station_setup(const fv_vehicle_model *model, double station, fv_vehicle_load_station *out,
                                  char *error, size_t error_size)
{
    const fv_vehicle_data *data = model->data;
    const int n = model->n, nt = model->nt, np = data->n_parts, ne = data->n_elements;
    const double *gx = data->load_gauss, *gw = data->load_gauss + 4;
    double theta_cut[FV_VEHICLE_MAX_TORSION], dphi_cut[FV_VEHICLE_MAX_BENDING];
    int e, j, i, p;
    if (!data->has_loads) {
        (void)snprintf(error, error_size, "the vehicle data carries no internal-load records (export it again)");
        return -1;
    }
    if (!(isfinite(station) && station >= 0.0 && station <= data->length)) {
        (void)snprintf(error, error_size, "load station outside the body");
        return -1;
    }
    memset(out, 0, sizeof *out);
    out->station = station;
    /* pieces: [nodes[e], min(nodes[e + 1], s)] for every element that starts before the cut */
    for (e = 0; e < ne && station > 0.0 && (e == 0 || data->nodes[e] < station); ++e) {
        const double left = data->nodes[e];
        const double right = data->nodes[e + 1] < station ? data->nodes[e + 1] : station;
        const double length = right - left, h = data->nodes[e + 1] - data->nodes[e];
        const double *mass = data->element_mass + 2 * e, *inertia = data->element_roll_inertia + 2 * e;
        for (j = 0; j < 4; ++j) {
            const double s = left + length * gx[j], w = length * gw[j];
            double xi = (s - data->nodes[e]) / h;
            double m, ix, x, lever, phi[FV_VEHICLE_MAX_BENDING], dphi[FV_VEHICLE_MAX_BENDING];
            if (xi < 0.0) xi = 0.0;
            if (xi > 1.0) xi = 1.0;
            fv_vehicle_element_bending(data, e, xi, n, phi, dphi);
            m = mass[0] + (mass[1] - mass[0]) * xi;
            ix = inertia[0] + (inertia[1] - inertia[0]) * xi;
            x = data->cg - s;
            lever = station - s;
            out->m[0] += m * w;
            out->m[1] += m * x * w;
            out->m_lev[0] += m * lever * w;
            out->m_lev[1] += m * x * lever * w;
            for (i = 0; i < n; ++i) {
                out->m_phi[i] += m * phi[i] * w;
                out->m_x_phi[i] += m * x * phi[i] * w;
                out->m_phi_lev[i] += m * phi[i] * lever * w;
            }
            out->ix += ix * w;
            for (i = 0; i < nt; ++i) {
                const double *dofs = data->torsion_dofs + (size_t)i * (ne + 1);
                out->ix_theta[i] += ix * (dofs[e] * (1.0 - xi) + dofs[e + 1] * xi) * w;
            }
            for (p = 0; p < np; ++p) {
                const double g = part_density(data, p, s);
                out->g[p][0] += g * w;
                out->g[p][1] += g * x * w;
                out->g_lev[p][0] += g * lever * w;
                out->g_lev[p][1] += g * x * lever * w;
                for (i = 0; i < n; ++i) {
                    out->g_phi[p][i] += g * phi[i] * w;
                    out->g_dphi[p][i] += g * dphi[i] * w;
                    out->g_phi_lev[p][i] += g * phi[i] * lever * w;
                    out->g_dphi_lev[p][i] += g * dphi[i] * lever * w;
                }
            }
        }
        if (right >= station) {
            break;
        }
    }
    fv_vehicle_station_modes(data, station, n, nt, out->phi_cut, dphi_cut, theta_cut);
    return 0;
}

static double dot(const double *a, const double *b, int n)
{
    double sum = 0.0;
    int i;
    for (i = 0; i < n; ++i) sum += a[i] * b[i];
    return sum;
}

/* LoadModel.rigid_part_amplitudes: the forces of the lift parts whose resultant is force and whose
   moment about the CG is moment (plane z: M_y; plane y: M_z) */
static void rigid_part_amplitudes(const fv_vehicle_model *model, double force, double moment, int plane_z, double *u)
{
    const fv_vehicle_data *data = model->data;
    const double *c = data->part_centroid;
    const double target = data->cg * force + (plane_z ? moment : -moment);
    double fixed_sum = 0.0, free_force, free_moment, uc = 0.0;
    const int i1 = model->free_0, i2 = model->free_1;
    int p;
    for (p = 0; p < data->n_parts; ++p) {
        u[p] = 0.0;
        if (!isnan(data->part_fixed[p])) {
            u[p] = data->part_fixed[p] * force;
            fixed_sum += data->part_fixed[p];
        }
    }
    free_force = force * (1.0 - fixed_sum);
    for (p = 0; p < data->n_parts; ++p) uc += u[p] * c[p];
    free_moment = target - uc;
    u[i2] = (free_moment - free_force * c[i1]) / (c[i2] - c[i1]);
    u[i1] = free_force - u[i2];
}

typedef struct {
    double fx, fy, fz, my, mz, mx;
} point_loads;

/* LoadModel.loads.add_point for one cut */
static void add_point(point_loads *P, double cut, double w_cut, double v_cut, double station, double fx_p,
                      double fy_p, double fz_p, double w_p, double v_p, double mx_p)
{
    const double lever = cut - station, w_rel = w_p - w_cut, v_rel = v_p - v_cut;
    if (!(cut > station)) {
        return;
    }
    P->fx += fx_p;
    P->fy += fy_p;
    P->fz += fz_p;
    P->my += w_rel * fx_p - lever * fz_p;
    P->mz += lever * fy_p - v_rel * fx_p;
    P->mx += mx_p;
}

void fv_vehicle_loads(const fv_vehicle_model *model, const fv_vehicle_load_station *stations, int n_stations,
                      const double *x, const fv_vehicle_inputs *inputs, double *out)
{
    const fv_vehicle_data *data = model->data;
    const int n = model->n, nt = model->nt, np = data->n_parts;
    double d[FV_VEHICLE_MAX_STATE], forces[3], moments[3], air[8], fx_aero, coefficients[6];
    double weights[FV_VEHICLE_MAX_PARTS], qs_w[FV_VEHICLE_MAX_PARTS], u_z[FV_VEHICLE_MAX_PARTS], u_y[FV_VEHICLE_MAX_PARTS];
    double a_zeta[FV_VEHICLE_MAX_BENDING], a_eta[FV_VEHICLE_MAX_BENDING], a_gamma[FV_VEHICLE_MAX_TORSION];
    double fin_fy = 0.0, fin_fz = 0.0, qs, qsd, speed, inv_m, thrust, rot_z, rot_y, rot_x;
    double noz_phi[FV_VEHICLE_MAX_BENDING], noz_dphi[FV_VEHICLE_MAX_BENDING], theta[FV_VEHICLE_MAX_TORSION];
    double ax_phi[FV_VEHICLE_MAX_BENDING], ax_dphi[FV_VEHICLE_MAX_BENDING];
    double w_n, v_n, slope_z, slope_y, w_a = 0.0, v_a = 0.0, sz = 0.0, sy = 0.0, axial_station;
    const double p = x[10], q = x[11], r = x[12];
    const double *zeta = x + 13, *zeta_d = x + 13 + n, *eta = x + 13 + 2 * n, *eta_d = x + 13 + 3 * n;
    const double *gamma = x + 13 + 4 * n;
    double p_dot, q_dot, r_dot;
    int k, i, part, fins;

    fv_vehicle_load_quantities(model, x, inputs, d, forces, moments, air, &fx_aero);
    fv_vehicle_coefficients(data, air[4], air[5], air[6], inputs->motor_on, coefficients);
    qs = air[7] * data->area;
    qsd = qs * data->diameter;
    fins = inputs->fin_pitch != 0.0 || inputs->fin_yaw != 0.0 || inputs->fin_roll != 0.0;
    if (fins) { /* FlexibleVehicleModel.fin_loads */
        const double qs_fin = air[7] * data->area;
        fin_fy = qs_fin * data->fin_cy_delta * inputs->fin_yaw;
        fin_fz = -qs_fin * data->fin_cn_delta * inputs->fin_pitch;
    }
    fv_vehicle_lift_part_weights(model, air[6], weights);
    p_dot = d[10];
    q_dot = d[11];
    r_dot = d[12];
    inv_m = 1.0 / data->mass;
    speed = air[3];
    thrust = inputs->thrust;
    for (i = 0; i < n; ++i) {
        const double zdd = d[13 + n + i], edd = d[13 + 3 * n + i];
        a_zeta[i] = zdd + 2.0 * p * eta_d[i] + (q * r + p_dot) * eta[i] - (p * p + q * q) * zeta[i];
        a_eta[i] = edd - 2.0 * p * zeta_d[i] + (q * r - p_dot) * zeta[i] - (p * p + r * r) * eta[i];
    }
    for (i = 0; i < nt; ++i) {
        a_gamma[i] = d[13 + 4 * n + nt + i] - (p * p + 0.5 * (q * q + r * r)) * gamma[i];
    }
    for (part = 0; part < np; ++part) {
        qs_w[part] = qs * weights[part];
    }
    rigid_part_amplitudes(model, -qs * coefficients[2], qsd * coefficients[4], 1, u_z);
    rigid_part_amplitudes(model, qs * coefficients[1], qsd * coefficients[5], 0, u_y);
    rot_z = p * r - q_dot;
    rot_y = r_dot + p * q;
    rot_x = -(q * q + r * r);
    /* the point loads' modes */
    fv_vehicle_station_modes(data, data->nozzle_station, n, nt, noz_phi, noz_dphi, theta);
    w_n = dot(noz_phi, zeta, n);
    v_n = dot(noz_phi, eta, n);
    slope_z = dot(noz_dphi, zeta, n);
    slope_y = dot(noz_dphi, eta, n);
    if (model->options.axial_force_follower) {
        axial_station = data->axial_station;
        fv_vehicle_station_modes(data, axial_station, n, nt, ax_phi, ax_dphi, theta);
        w_a = dot(ax_phi, zeta, n);
        v_a = dot(ax_phi, eta, n);
        sz = dot(ax_dphi, zeta, n);
        sy = dot(ax_dphi, eta, n);
    } else {
        axial_station = data->cg;
    }

    for (k = 0; k < n_stations; ++k) {
        const fv_vehicle_load_station *st = stations + k;
        const double cut = st->station;
        double vz = 0.0, lever_z = 0.0, vy = 0.0, lever_y = 0.0, fx, w_cut, v_cut, axial_w = 0.0, axial_v = 0.0;
        double torque, bend_y_extra, bend_z_extra;
        point_loads P = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
        double *o = out + FV_VEHICLE_N_LOADS * k;
        /* distributed aerodynamic load */
        for (part = 0; part < np; ++part) {
            vz += st->g[part][0] * u_z[part];
            lever_z += st->g_lev[part][0] * u_z[part];
            vy += st->g[part][0] * u_y[part];
            lever_y += st->g_lev[part][0] * u_y[part];
        }
        for (part = 0; part < np; ++part) {
            vz += st->g[part][1] * (qs_w[part] * q / speed);
            lever_z += st->g_lev[part][1] * (qs_w[part] * q / speed);
            vy -= st->g[part][1] * (qs_w[part] * r / speed);
            lever_y -= st->g_lev[part][1] * (qs_w[part] * r / speed);
        }
        if (n) {
            for (part = 0; part < np; ++part) {
                for (i = 0; i < n; ++i) {
                    vz -= st->g_dphi[part][i] * qs_w[part] * zeta[i] + st->g_phi[part][i] * qs_w[part] * (zeta_d[i] / speed);
                    lever_z -= st->g_dphi_lev[part][i] * qs_w[part] * zeta[i] +
                               st->g_phi_lev[part][i] * qs_w[part] * (zeta_d[i] / speed);
                    vy -= st->g_dphi[part][i] * qs_w[part] * eta[i] + st->g_phi[part][i] * qs_w[part] * (eta_d[i] / speed);
                    lever_y -= st->g_dphi_lev[part][i] * qs_w[part] * eta[i] +
                               st->g_phi_lev[part][i] * qs_w[part] * (eta_d[i] / speed);
                }
            }
        }
        /* d'Alembert load of the mass distribution */
        vz = vz - st->m[0] * forces[2] * inv_m - st->m[1] * rot_z;
        lever_z = lever_z - st->m_lev[0] * forces[2] * inv_m - st->m_lev[1] * rot_z;
        vy = vy - st->m[0] * forces[1] * inv_m - st->m[1] * rot_y;
        lever_y = lever_y - st->m_lev[0] * forces[1] * inv_m - st->m_lev[1] * rot_y;
        if (n) {
            vz -= dot(st->m_phi, a_zeta, n);
            lever_z -= dot(st->m_phi_lev, a_zeta, n);
            vy -= dot(st->m_phi, a_eta, n);
            lever_y -= dot(st->m_phi_lev, a_eta, n);
        }
        fx = -st->m[0] * forces[0] * inv_m - st->m[1] * rot_x;
        w_cut = dot(st->phi_cut, zeta, n);
        v_cut = dot(st->phi_cut, eta, n);
        if (n) {
            axial_w = -dot(st->m_phi, zeta, n) * forces[0] * inv_m - dot(st->m_x_phi, zeta, n) * rot_x;
            axial_v = -dot(st->m_phi, eta, n) * forces[0] * inv_m - dot(st->m_x_phi, eta, n) * rot_x;
        }
        if (model->has_cg_offset) { /* the mass line lies (y_c, z_c) beside the axis: its axial load's arm */
            axial_w += model->cg_offset[1] * fx;
            axial_v += model->cg_offset[0] * fx;
        }
        torque = -st->ix * p_dot;
        if (nt) {
            torque -= dot(st->ix_theta, a_gamma, nt);
        }
        bend_y_extra = -st->ix * (p * r);
        bend_z_extra = st->ix * (p * q);
        /* point loads ahead of the cut */
        { /* the thrust along its (possibly misaligned) direction at the deflected nozzle */
            const double *dir = model->thrust_direction, axial = thrust * dir[0];
            add_point(&P, cut, w_cut, v_cut, data->nozzle_station, axial, thrust * dir[1] - axial * slope_y,
                      thrust * dir[2] - axial * slope_z, w_n, v_n, 0.0);
        }
        add_point(&P, cut, w_cut, v_cut, axial_station, fx_aero, -fx_aero * sy, -fx_aero * sz, w_a, v_a, 0.0);
        add_point(&P, cut, w_cut, v_cut, data->fin_station, 0.0, fin_fy, fin_fz, 0.0, 0.0, moments[0]);
        for (part = 0; part < np; ++part) {
            if (data->part_shape[part] == 3) { /* a point lift part: rigid amplitude and strip increments */
                const double s0 = data->part_start[part], x0 = data->cg - s0;
                double fz_p = u_z[part] + qs_w[part] * q * x0 / speed;
                double fy_p = u_y[part] - qs_w[part] * r * x0 / speed;
                if (n) {
                    double phi0[FV_VEHICLE_MAX_BENDING], dphi0[FV_VEHICLE_MAX_BENDING];
                    fv_vehicle_station_modes(data, s0, n, nt, phi0, dphi0, theta);
                    fz_p -= qs_w[part] * (dot(dphi0, zeta, n) + dot(phi0, zeta_d, n) / speed);
                    fy_p -= qs_w[part] * (dot(dphi0, eta, n) + dot(phi0, eta_d, n) / speed);
                }
                add_point(&P, cut, w_cut, v_cut, s0, 0.0, fy_p, fz_p, 0.0, 0.0, 0.0);
            }
        }
        o[0] = fx + P.fx;
        o[1] = vy + P.fy;
        o[2] = vz + P.fz;
        o[3] = torque + P.mx;
        o[4] = -lever_z + axial_w - w_cut * fx + bend_y_extra + P.my;
        o[5] = lever_y - axial_v + v_cut * fx + bend_z_extra + P.mz;
    }
}
