/*
 * thrust.h -- motor thrust against time (the C twin of flexvehicle.thrust.ThrustCurve).
 *
 *     thrust(t) = thrust_scale * curve(t - ignition_time_s)
 *
 * Curves: the constant burn of vehicle A's motor (90 kN for 0 <= t' < 4 s), or a table read from
 * a CSV `time_s,thrust_N` or a RASP `.eng` file (linear interpolation, zero outside the table;
 * an .eng table whose first point is at t > 0 gets (0 s, 0 N) put before it). Files are read as
 * untrusted input exactly as flexvehicle.files.read_text does (opened with O_NONBLOCK so that a
 * FIFO cannot block, regular files only, at most 16 MiB, UTF-8 with an optional BOM), and every
 * refusal is the one-line message flexvehicle.thrust raises (same text).
 */
#ifndef FV_THRUST_H
#define FV_THRUST_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Vehicle A's motor (SPEC section 6) and the file size limit (flexvehicle.files). */
#define FV_VEHICLE_A_THRUST_N 90.0e3
#define FV_VEHICLE_A_BURN_TIME_S 4.0
#define FV_MAX_THRUST_CURVE_BYTES (16L * 1024L * 1024L)

typedef struct {
    int is_table;            /* 0: constant thrust for start_s <= t' < end_s; 1: table */
    size_t n_points;         /* table points (2 for the constant curve) */
    double *time_s;          /* table times [s], strictly increasing, >= 0 (malloc; NULL if constant) */
    double *thrust_n;        /* table thrusts [N], >= 0 (malloc; NULL if constant) */
    double constant_thrust_n;
    double start_s, end_s;   /* first and last curve time [s] */
    double thrust_scale;     /* 0 .. 100 */
    double ignition_time_s;  /* flight time of the curve's t' = 0 [s] */
} fv_thrust_curve;

/* The vehicle A motor with the given options (no allocation; fv_thrust_curve_free is a no-op). */
void fv_thrust_curve_vehicle_a(fv_thrust_curve *curve, double thrust_scale, double ignition_time_s);

/*
 * Read a thrust curve file by its suffix (.csv or .eng, any case), scale 1, ignition 0.
 * path is used as given and appears in the messages as Python's str(Path(path)) would (the
 * caller normalizes it). Returns 0, or -1 with *curve untouched and Python's message.
 */
int fv_thrust_curve_read_file(const char *path, fv_thrust_curve *curve, char *message, size_t message_size);

/* Release a table read by fv_thrust_curve_read_file (and zero the pointers). */
void fv_thrust_curve_free(fv_thrust_curve *curve);

/* Thrust [N] at flight time t_s [s]; side -1/0/+1 as ThrustCurve.thrust_n_scalar: the limit from
   the left, the value as the table states it, the limit from the right. */
double fv_thrust_n(const fv_thrust_curve *curve, double t_s, int side);

/* A 64-bit FNV-1a hash of the curve's points (not of the options): tells whether a file read
   again gives the same table. */
uint64_t fv_thrust_curve_checksum(const fv_thrust_curve *curve);

#ifdef __cplusplus
}
#endif

#endif /* FV_THRUST_H */
