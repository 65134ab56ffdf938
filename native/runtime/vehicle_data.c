/*
 * vehicle_data.c -- read the vehicle data file that flexvehicle.runtime_data writes.
 *
 * Format (little-endian; flexvehicle/runtime_data.py is the reference): a 32-byte header (magic
 * "FVVEHDAT", uint32 version, uint32 header size, uint64 total size, uint64 CRC-32 of the bytes
 * after the header), then records of a 24-byte NUL-padded name, uint32 type (0 float64,
 * 1 int32, 2 bytes), uint32 count and the data padded to 8 bytes. Every size is checked against
 * the buffer before it is read, every record the model needs must be present with the expected
 * count, and every number must be finite and in range: a short, corrupt or foreign file is an
 * error with a message, never a crash. The parsed data lives in one allocation.
 */
#if !defined(_WIN32) && !defined(_POSIX_C_SOURCE)
#define _POSIX_C_SOURCE 200809L /* open, fstat, read, O_NONBLOCK */
#endif
#include "vehicle.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#if !defined(_WIN32)
#include <fcntl.h>
#include <unistd.h>
#endif

#if !defined(S_ISREG) && defined(S_IFMT) && defined(S_IFREG)
#define S_ISREG(mode) (((mode) & S_IFMT) == S_IFREG)
#endif

#define HEADER_SIZE 32u
#define NAME_SIZE 24u
#define FORMAT_VERSION 1u
#define MAX_RECORDS 128
#define MAX_AERO_TERMS 2000
#define MAX_AERO_EXPONENT 30

typedef struct {
    char name[NAME_SIZE + 1];
    unsigned int type;
    unsigned int count;
    const unsigned char *data;
} record;

static unsigned long long read_u64(const unsigned char *p)
{
    unsigned long long value = 0;
    int i;
    for (i = 7; i >= 0; --i) {
        value = (value << 8) | p[i];
    }
    return value;
}

static unsigned int read_u32(const unsigned char *p)
{
    return (unsigned int)p[0] | ((unsigned int)p[1] << 8) | ((unsigned int)p[2] << 16) | ((unsigned int)p[3] << 24);
}

static double read_f64(const unsigned char *p)
{
    unsigned long long bits = read_u64(p);
    double value;
    memcpy(&value, &bits, sizeof value);
    return value;
}

static int read_i32(const unsigned char *p)
{
    unsigned int bits = read_u32(p);
    int value;
    memcpy(&value, &bits, sizeof value);
    return value;
}

static unsigned long long crc32(const unsigned char *data, size_t size)
{
    /* CRC-32 (ISO-HDLC, zlib's), bitwise: about 1 ms for a 120 kB file, once per instance */
    unsigned long crc = 0xFFFFFFFFUL;
    size_t i;
    int bit;
    for (i = 0; i < size; ++i) {
        crc ^= data[i];
        for (bit = 0; bit < 8; ++bit) {
            crc = (crc >> 1) ^ (0xEDB88320UL & (0UL - (crc & 1UL)));
        }
    }
    return (unsigned long long)((crc ^ 0xFFFFFFFFUL) & 0xFFFFFFFFUL);
}

typedef struct {
    record records[MAX_RECORDS];
    int n_records;
    char *error;
    size_t error_size;
    /* the arena being filled */
    double *doubles;
    size_t n_doubles, doubles_used;
    int *ints;
    size_t n_ints, ints_used;
    char *chars;
    size_t n_chars, chars_used;
} parser;

static const record *find(parser *ps, const char *name)
{
    int i;
    for (i = 0; i < ps->n_records; ++i) {
        if (strcmp(ps->records[i].name, name) == 0) {
            return &ps->records[i];
        }
    }
    return NULL;
}

static int fail(parser *ps, const char *format, const char *name, long expected, long found)
{
    (void)snprintf(ps->error, ps->error_size, format, name, expected, found);
    return -1;
}

/* Copy a float64 record of exactly `count` finite values into the arena. */
static int take_doubles(parser *ps, const char *name, long count, const double **out)
{
    const record *r = find(ps, name);
    long i;
    double *target;
    if (r == NULL) {
        return fail(ps, "vehicle data: record %s is missing (%ld values expected, %ld found)", name, count, 0);
    }
    if (r->type != 0u || (long)r->count != count) {
        return fail(ps, "vehicle data: record %s has the wrong type or size (%ld values expected, %ld found)", name,
                    count, (long)r->count);
    }
    if (ps->doubles_used + (size_t)count > ps->n_doubles) {
        return fail(ps, "vehicle data: record %s does not fit (%ld, %ld)", name, count, (long)ps->n_doubles);
    }
    target = ps->doubles + ps->doubles_used;
    for (i = 0; i < count; ++i) {
        target[i] = read_f64(r->data + 8 * i);
    }
    ps->doubles_used += (size_t)count;
    *out = target;
    return 0;
}

/* like take_doubles, but every value must be finite (NaN allowed only where allow_nan) */
static int take_finite(parser *ps, const char *name, long count, const double **out, int allow_nan)
{
    long i;
    if (take_doubles(ps, name, count, out) != 0) {
        return -1;
    }
    for (i = 0; i < count; ++i) {
        double v = (*out)[i];
        if (!(isfinite(v) || (allow_nan && isnan(v)))) {
            return fail(ps, "vehicle data: record %s holds a non-finite value at index %ld (of %ld)", name, i, count);
        }
    }
    return 0;
}

static int take_ints(parser *ps, const char *name, long count, const int **out, int low, int high)
{
    const record *r = find(ps, name);
    long i;
    int *target;
    if (r == NULL) {
        return fail(ps, "vehicle data: record %s is missing (%ld values expected, %ld found)", name, count, 0);
    }
    if (r->type != 1u || (long)r->count != count) {
        return fail(ps, "vehicle data: record %s has the wrong type or size (%ld values expected, %ld found)", name,
                    count, (long)r->count);
    }
    if (ps->ints_used + (size_t)count > ps->n_ints) {
        return fail(ps, "vehicle data: record %s does not fit (%ld, %ld)", name, count, (long)ps->n_ints);
    }
    target = ps->ints + ps->ints_used;
    for (i = 0; i < count; ++i) {
        target[i] = read_i32(r->data + 4 * i);
        if (target[i] < low || target[i] > high) {
            return fail(ps, "vehicle data: record %s holds an out-of-range value at index %ld (%ld)", name, i,
                        (long)target[i]);
        }
    }
    ps->ints_used += (size_t)count;
    *out = target;
    return 0;
}

static int take_string(parser *ps, const char *name, const char **out)
{
    const record *r = find(ps, name);
    char *target;
    if (r == NULL || r->type != 2u) {
        return fail(ps, "vehicle data: record %s is missing or not text (%ld, %ld)", name, 0, 0);
    }
    if (ps->chars_used + r->count + 1 > ps->n_chars || r->count >= FV_MAX_STRING) {
        return fail(ps, "vehicle data: record %s is too long (%ld, %ld)", name, (long)FV_MAX_STRING, (long)r->count);
    }
    if (memchr(r->data, 0, r->count) != NULL) {
        return fail(ps, "vehicle data: record %s holds a NUL byte (%ld, %ld)", name, 0, (long)r->count);
    }
    target = ps->chars + ps->chars_used;
    memcpy(target, r->data, r->count);
    target[r->count] = '\0';
    ps->chars_used += r->count + 1;
    *out = target;
    return 0;
}

static int positive(parser *ps, const char *what, double value)
{
    if (!(isfinite(value) && value > 0.0)) {
        return fail(ps, "vehicle data: %s must be positive and finite (%ld, %ld)", what, 0, 0);
    }
    return 0;
}

/* The vm_* records (runtime_data.variable_mass_records): n_fractions copies of data, each with the
   mass properties and modes of its burned fraction, every value checked like the constant-mass ones. */
static int parse_variable_mass(parser *ps, fv_vehicle_data *data)
{
    const record *r = find(ps, "vm_fractions");
    const int nb = data->nb, nt = data->nt, np = data->n_parts, ne = data->n_elements;
    const double *fractions, *propellant, *p;
    fv_vehicle_data *at;
    int n = r != NULL ? (int)r->count : 0, k, i;
    if (n < 2 || n > 101) {
        return fail(ps, "vehicle data: record %s holds %ld burned fractions (2..101 expected, %ld)", "vm_fractions",
                    (long)n, 0);
    }
    if (take_finite(ps, "vm_fractions", n, &fractions, 0) || take_finite(ps, "vm_propellant", 1, &propellant, 0)) {
        return -1;
    }
    if (fractions[0] != 0.0 || fractions[n - 1] != 1.0) {
        return fail(ps, "vehicle data: record %s must run from 0 to 1 (%ld, %ld)", "vm_fractions", 0, (long)n);
    }
    for (k = 0; k + 1 < n; ++k) {
        if (!(fractions[k + 1] > fractions[k])) {
            return fail(ps, "vehicle data: record %s not increasing at index %ld (of %ld)", "vm_fractions",
                        (long)k + 1, (long)n);
        }
    }
    if (positive(ps, "the propellant mass", propellant[0])) {
        return -1;
    }
    at = (fv_vehicle_data *)calloc((size_t)n, sizeof *at);
    if (at == NULL) {
        return fail(ps, "vehicle data: out of memory for %s (%ld, %ld)", "vm_fractions", (long)n, 0);
    }
    for (k = 0; k < n; ++k) {
        at[k] = *data; /* vm_n = 0 in the copies: they are constant-mass data */
    }
#define FV_VM_ROW(field, name, count)                                                      \
    do {                                                                                   \
        if (take_finite(ps, "vm_" name, (long)n * (long)(count), &p, 0) != 0) goto error;  \
        for (k = 0; k < n; ++k) at[k].field = p + (size_t)k * (size_t)(count);            \
    } while (0)
    if (take_finite(ps, "vm_mass", 4L * n, &p, 0) != 0) goto error;
    for (k = 0; k < n; ++k) {
        at[k].mass = p[4 * k];
        at[k].cg = p[4 * k + 1];
        at[k].inertia_roll = p[4 * k + 2];
        at[k].inertia_pitch = p[4 * k + 3];
        if (positive(ps, "the mass", at[k].mass) || positive(ps, "the roll inertia", at[k].inertia_roll) ||
            positive(ps, "the pitch inertia", at[k].inertia_pitch)) {
            goto error;
        }
    }
    FV_VM_ROW(bending_omega, "bending_omega", nb);
    FV_VM_ROW(bending_mass, "bending_mass", nb);
    FV_VM_ROW(torsion_omega, "torsion_omega", nt);
    FV_VM_ROW(torsion_inertia, "torsion_inertia", nt);
    FV_VM_ROW(part_x, "part_x", np);
    FV_VM_ROW(part_xx, "part_xx", np);
    FV_VM_ROW(part_phi, "part_phi", np * nb);
    FV_VM_ROW(part_x_phi, "part_x_phi", np * nb);
    FV_VM_ROW(part_dphi, "part_dphi", np * nb);
    FV_VM_ROW(part_x_dphi, "part_x_dphi", np * nb);
    FV_VM_ROW(part_phi_phi, "part_phi_phi", np * nb * nb);
    FV_VM_ROW(part_phi_dphi, "part_phi_dphi", np * nb * nb);
    FV_VM_ROW(nozzle_phi, "nozzle_phi", nb);
    FV_VM_ROW(nozzle_dphi, "nozzle_dphi", nb);
    FV_VM_ROW(nozzle_geometric, "nozzle_geometric", nb * nb);
    FV_VM_ROW(axial_phi, "axial_phi", nb);
    FV_VM_ROW(axial_dphi, "axial_dphi", nb);
    FV_VM_ROW(axial_geometric, "axial_geometric", nb * nb);
    FV_VM_ROW(phi_nose, "phi_nose", nb);
    FV_VM_ROW(phi_fin, "phi_fin", nb);
    FV_VM_ROW(theta_fin, "theta_fin", nt);
    FV_VM_ROW(theta_nose, "theta_nose", nt);
    FV_VM_ROW(bending_dofs, "bending_dofs", nb * 2 * (ne + 1));
    FV_VM_ROW(torsion_dofs, "torsion_dofs", nt * (ne + 1));
    /* the mass distribution of every fraction (runtime_data.LOAD_MASS_RECORDS) for the loads of
       the burning vehicle; without it (an older file) the fractions' copies carry no loads */
    if (data->has_loads && find(ps, "vm_element_mass") != NULL) {
        FV_VM_ROW(element_mass, "element_mass", 2 * ne);
        FV_VM_ROW(element_roll_inertia, "element_roll_inertia", 2 * ne);
    } else {
        for (k = 0; k < n; ++k) at[k].has_loads = 0;
    }
#undef FV_VM_ROW
    for (k = 0; k < n; ++k) {
        for (i = 0; i < nb; ++i) {
            if (positive(ps, "a bending frequency", at[k].bending_omega[i]) ||
                positive(ps, "a generalized mass", at[k].bending_mass[i])) {
                goto error;
            }
        }
        for (i = 0; i < nt; ++i) {
            if (positive(ps, "a torsion frequency", at[k].torsion_omega[i]) ||
                positive(ps, "a generalized inertia", at[k].torsion_inertia[i])) {
                goto error;
            }
        }
    }
    data->vm_n = n;
    data->vm_fractions = fractions;
    data->vm_propellant_mass = propellant[0];
    data->vm_at = at;
    return 0;

error:
    free(at);
    return -1;
}

fv_vehicle_data *fv_vehicle_data_parse(const unsigned char *bytes, size_t size, char *error, size_t error_size)
{
    parser ps;
    fv_vehicle_data *data = NULL;
    size_t offset, total_doubles = 0, total_ints = 0, total_chars = 0;
    const double *v;
    const int *sizes, *iv;
    int nb, nt, ne, np, k, m, total_terms = 0;
    unsigned char *storage;

    memset(&ps, 0, sizeof ps);
    ps.error = error;
    ps.error_size = error_size;
    if (error_size > 0) {
        error[0] = '\0';
    }
    if (bytes == NULL || size < HEADER_SIZE || memcmp(bytes, "FVVEHDAT", 8) != 0) {
        (void)snprintf(error, error_size, "vehicle data: not a flexvehicle vehicle data file (%lu bytes)",
                       (unsigned long)size);
        return NULL;
    }
    if (read_u32(bytes + 8) != FORMAT_VERSION || read_u32(bytes + 12) != HEADER_SIZE) {
        (void)snprintf(error, error_size, "vehicle data: format version %u, this code reads version %u",
                       read_u32(bytes + 8), FORMAT_VERSION);
        return NULL;
    }
    if (read_u64(bytes + 16) != (unsigned long long)size) {
        (void)snprintf(error, error_size, "vehicle data: the file has %lu bytes, its header says %llu (truncated?)",
                       (unsigned long)size, read_u64(bytes + 16));
        return NULL;
    }
    if (crc32(bytes + HEADER_SIZE, size - HEADER_SIZE) != read_u64(bytes + 24)) {
        (void)snprintf(error, error_size, "vehicle data: checksum mismatch (the file is corrupt)");
        return NULL;
    }
    /* the record directory, bounds checked */
    offset = HEADER_SIZE;
    while (offset < size) {
        record *r;
        size_t element, payload;
        if (ps.n_records >= MAX_RECORDS || size - offset < NAME_SIZE + 8u) {
            (void)snprintf(error, error_size, "vehicle data: malformed record directory at byte %lu",
                           (unsigned long)offset);
            return NULL;
        }
        r = &ps.records[ps.n_records];
        memcpy(r->name, bytes + offset, NAME_SIZE);
        r->name[NAME_SIZE] = '\0';
        r->type = read_u32(bytes + offset + NAME_SIZE);
        r->count = read_u32(bytes + offset + NAME_SIZE + 4);
        offset += NAME_SIZE + 8u;
        element = r->type == 0u ? 8u : r->type == 1u ? 4u : r->type == 2u ? 1u : 0u;
        if (element == 0u || r->count > (size - offset) / element) {
            (void)snprintf(error, error_size, "vehicle data: record %.24s of type %u and %u elements overruns the file",
                           r->name, r->type, r->count);
            return NULL;
        }
        payload = element * r->count;
        r->data = bytes + offset;
        offset += payload + ((8u - payload % 8u) % 8u);
        if (offset > size) {
            (void)snprintf(error, error_size, "vehicle data: record %.24s overruns the file", r->name);
            return NULL;
        }
        if (r->type == 0u) {
            total_doubles += r->count;
        } else if (r->type == 1u) {
            total_ints += r->count;
        } else {
            total_chars += r->count + 1u;
        }
        ps.n_records++;
    }
    /* one allocation: the struct, then doubles, ints and chars */
    storage = (unsigned char *)calloc(1, sizeof(fv_vehicle_data) + 8u * total_doubles + 4u * total_ints + total_chars + 16u);
    if (storage == NULL) {
        (void)snprintf(error, error_size, "vehicle data: out of memory");
        return NULL;
    }
    data = (fv_vehicle_data *)(void *)storage;
    data->storage = storage;
    ps.doubles = (double *)(void *)(storage + sizeof(fv_vehicle_data) + (8u - sizeof(fv_vehicle_data) % 8u) % 8u);
    ps.n_doubles = total_doubles;
    ps.ints = (int *)(void *)(ps.doubles + total_doubles);
    ps.n_ints = total_ints;
    ps.chars = (char *)(ps.ints + total_ints);
    ps.n_chars = total_chars;

    if (take_ints(&ps, "sizes", 4, &sizes, 0, 100000) != 0) {
        goto error;
    }
    nb = sizes[0];
    nt = sizes[1];
    ne = sizes[2];
    np = sizes[3];
    if (nb < 1 || nb > FV_VEHICLE_MAX_BENDING || nt < 1 || nt > FV_VEHICLE_MAX_TORSION || ne < 1 || ne > 1000 ||
        np < 2 || np > FV_VEHICLE_MAX_PARTS) {
        (void)snprintf(error, error_size,
                       "vehicle data: %d bending modes (1..%d), %d torsion modes (1..%d), %d elements (1..1000), "
                       "%d lift parts (2..%d): out of range",
                       nb, FV_VEHICLE_MAX_BENDING, nt, FV_VEHICLE_MAX_TORSION, ne, np, FV_VEHICLE_MAX_PARTS);
        goto error;
    }
    data->nb = nb;
    data->nt = nt;
    data->n_elements = ne;
    data->n_parts = np;
    if (take_finite(&ps, "mass", 4, &v, 0) != 0) goto error;
    data->mass = v[0]; data->cg = v[1]; data->inertia_roll = v[2]; data->inertia_pitch = v[3];
    if (take_finite(&ps, "reference", 3, &v, 0) != 0) goto error;
    data->area = v[0]; data->diameter = v[1]; data->length = v[2];
    if (take_finite(&ps, "stations", 4, &v, 0) != 0) goto error;
    data->fin_station = v[0]; data->nozzle_station = v[1]; data->axial_station = v[2]; data->imu_station_default = v[3];
    if (take_finite(&ps, "fins", 4, &v, 0) != 0) goto error;
    data->clp = v[0]; data->fin_cn_delta = v[1]; data->fin_cy_delta = v[2]; data->fin_cl_delta = v[3];
    if (take_finite(&ps, "damping", 2, &v, 0) != 0) goto error;
    data->bending_damping_default = v[0]; data->torsion_damping_default = v[1];
    if (take_finite(&ps, "gravity", 1, &v, 0) != 0) goto error;
    data->gravity = v[0];
    if (positive(&ps, "the mass", data->mass) || positive(&ps, "the roll inertia", data->inertia_roll) ||
        positive(&ps, "the pitch inertia", data->inertia_pitch) || positive(&ps, "the reference area", data->area) ||
        positive(&ps, "the reference length", data->diameter) || positive(&ps, "the length", data->length)) {
        goto error;
    }
    if (take_finite(&ps, "bending_omega", nb, &data->bending_omega, 0) ||
        take_finite(&ps, "bending_mass", nb, &data->bending_mass, 0) ||
        take_finite(&ps, "torsion_omega", nt, &data->torsion_omega, 0) ||
        take_finite(&ps, "torsion_inertia", nt, &data->torsion_inertia, 0)) {
        goto error;
    }
    for (k = 0; k < nb; ++k) {
        if (positive(&ps, "a bending frequency", data->bending_omega[k]) ||
            positive(&ps, "a generalized mass", data->bending_mass[k])) {
            goto error;
        }
    }
    for (k = 0; k < nt; ++k) {
        if (positive(&ps, "a torsion frequency", data->torsion_omega[k]) ||
            positive(&ps, "a generalized inertia", data->torsion_inertia[k])) {
            goto error;
        }
    }
    if (take_finite(&ps, "part_fixed", np, &data->part_fixed, 1) ||
        take_finite(&ps, "part_centroid", np, &data->part_centroid, 0) ||
        take_finite(&ps, "part_x", np, &data->part_x, 0) || take_finite(&ps, "part_xx", np, &data->part_xx, 0) ||
        take_finite(&ps, "part_phi", (long)np * nb, &data->part_phi, 0) ||
        take_finite(&ps, "part_x_phi", (long)np * nb, &data->part_x_phi, 0) ||
        take_finite(&ps, "part_dphi", (long)np * nb, &data->part_dphi, 0) ||
        take_finite(&ps, "part_x_dphi", (long)np * nb, &data->part_x_dphi, 0) ||
        take_finite(&ps, "part_phi_phi", (long)np * nb * nb, &data->part_phi_phi, 0) ||
        take_finite(&ps, "part_phi_dphi", (long)np * nb * nb, &data->part_phi_dphi, 0)) {
        goto error;
    }
    m = 0;
    for (k = 0; k < np; ++k) {
        m += isnan(data->part_fixed[k]) ? 1 : 0;
    }
    if (m != 2) {
        (void)snprintf(error, error_size, "vehicle data: exactly two lift parts need a free weight, found %d", m);
        goto error;
    }
    if (take_finite(&ps, "nozzle_phi", nb, &data->nozzle_phi, 0) ||
        take_finite(&ps, "nozzle_dphi", nb, &data->nozzle_dphi, 0) ||
        take_finite(&ps, "nozzle_geometric", (long)nb * nb, &data->nozzle_geometric, 0) ||
        take_finite(&ps, "axial_phi", nb, &data->axial_phi, 0) ||
        take_finite(&ps, "axial_dphi", nb, &data->axial_dphi, 0) ||
        take_finite(&ps, "axial_geometric", (long)nb * nb, &data->axial_geometric, 0) ||
        take_finite(&ps, "phi_nose", nb, &data->phi_nose, 0) || take_finite(&ps, "phi_fin", nb, &data->phi_fin, 0) ||
        take_finite(&ps, "theta_fin", nt, &data->theta_fin, 0) ||
        take_finite(&ps, "theta_nose", nt, &data->theta_nose, 0) ||
        take_finite(&ps, "nodes", ne + 1, &data->nodes, 0) ||
        take_finite(&ps, "bending_dofs", (long)nb * 2 * (ne + 1), &data->bending_dofs, 0) ||
        take_finite(&ps, "torsion_dofs", (long)nt * (ne + 1), &data->torsion_dofs, 0)) {
        goto error;
    }
    if (data->nodes[0] != 0.0 || data->nodes[ne] != data->length) {
        (void)snprintf(error, error_size, "vehicle data: the mesh does not span the body [0, L]");
        goto error;
    }
    for (k = 0; k < ne; ++k) {
        if (!(data->nodes[k + 1] > data->nodes[k])) {
            (void)snprintf(error, error_size, "vehicle data: mesh nodes not increasing at node %d", k + 1);
            goto error;
        }
    }
    /* GANAM models */
    if (take_ints(&ps, "aero_terms", 7, &iv, 0, MAX_AERO_TERMS) != 0) goto error;
    for (k = 0; k < 7; ++k) {
        data->aero[k].n_terms = iv[k];
        total_terms += iv[k];
    }
    if (take_ints(&ps, "aero_inputs", 21, &iv, -1, 2) != 0) goto error;
    for (k = 0; k < 7; ++k) {
        int seen = 0;
        data->aero[k].n_inputs = 0;
        for (m = 0; m < 3; ++m) {
            int variable = iv[3 * k + m];
            data->aero[k].inputs[m] = variable;
            if (variable >= 0) {
                if ((seen >> variable) & 1 || data->aero[k].n_inputs != m) {
                    (void)snprintf(error, error_size, "vehicle data: aero model %d has repeated or gapped inputs", k);
                    goto error;
                }
                seen |= 1 << variable;
                data->aero[k].n_inputs++;
            }
        }
    }
    {
        const int *exponents;
        const double *coefficients;
        int offset_terms = 0;
        if (take_ints(&ps, "aero_exponents", 3L * total_terms, &exponents, 0, MAX_AERO_EXPONENT) ||
            take_finite(&ps, "aero_coefficients", total_terms, &coefficients, 0)) {
            goto error;
        }
        data->aero_max_exponent[0] = data->aero_max_exponent[1] = data->aero_max_exponent[2] = 0;
        for (k = 0; k < 7; ++k) {
            int t;
            data->aero[k].exponents = exponents + 3 * offset_terms;
            data->aero[k].coefficients = coefficients + offset_terms;
            for (t = 0; t < data->aero[k].n_terms; ++t) {
                for (m = 0; m < 3; ++m) {
                    int e = data->aero[k].exponents[3 * t + m];
                    int variable = data->aero[k].inputs[m];
                    if (e > 0 && variable < 0) {
                        (void)snprintf(error, error_size, "vehicle data: aero model %d: exponent of a missing input", k);
                        goto error;
                    }
                    if (variable >= 0 && e > data->aero_max_exponent[variable]) {
                        data->aero_max_exponent[variable] = e;
                    }
                }
            }
            offset_terms += data->aero[k].n_terms;
        }
    }
    {
        const record *rc = find(&ps, "cn_alpha_coefficients"), *rm = find(&ps, "cm_alpha_coefficients");
        if (rc == NULL || rm == NULL || rc->count > MAX_AERO_TERMS || rm->count > MAX_AERO_TERMS) {
            (void)snprintf(error, error_size, "vehicle data: the lift-slope polynomials are missing or too long");
            goto error;
        }
        data->n_cn_alpha = (int)rc->count;
        data->n_cm_alpha = (int)rm->count;
        if (take_finite(&ps, "cn_alpha_coefficients", data->n_cn_alpha, &data->cn_alpha_coefficients, 0) ||
            take_ints(&ps, "cn_alpha_exponents", data->n_cn_alpha, &data->cn_alpha_exponents, 0, MAX_AERO_EXPONENT) ||
            take_finite(&ps, "cm_alpha_coefficients", data->n_cm_alpha, &data->cm_alpha_coefficients, 0) ||
            take_ints(&ps, "cm_alpha_exponents", data->n_cm_alpha, &data->cm_alpha_exponents, 0, MAX_AERO_EXPONENT)) {
            goto error;
        }
        data->max_lift_exponent = 0;
        for (k = 0; k < data->n_cn_alpha; ++k) {
            if (data->cn_alpha_exponents[k] > data->max_lift_exponent) data->max_lift_exponent = data->cn_alpha_exponents[k];
        }
        for (k = 0; k < data->n_cm_alpha; ++k) {
            if (data->cm_alpha_exponents[k] > data->max_lift_exponent) data->max_lift_exponent = data->cm_alpha_exponents[k];
        }
    }
    if (take_string(&ps, "vehicle_file", &data->vehicle_file) || take_string(&ps, "aero_model_file", &data->aero_model_file)) {
        goto error;
    }
    /* the internal loads (SPEC section 12; runtime_data.load_records): optional, a data file
       without them serves everything but the loads */
    if (find(&ps, "load_gauss") != NULL) {
        if (take_finite(&ps, "load_gauss", 8, &data->load_gauss, 0) ||
            take_finite(&ps, "element_mass", 2L * ne, &data->element_mass, 0) ||
            take_finite(&ps, "element_roll_inertia", 2L * ne, &data->element_roll_inertia, 0) ||
            take_ints(&ps, "part_shape", np, &data->part_shape, 0, 3) ||
            take_finite(&ps, "part_start", np, &data->part_start, 0) ||
            take_finite(&ps, "part_end", np, &data->part_end, 0)) {
            goto error;
        }
        data->has_loads = 1;
    }
    /* variable mass after the loads: its per-fraction copies of the data take the load records and
       the fraction's m(s), i_x(s) (vm_element_mass, vm_element_roll_inertia) */
    if (find(&ps, "vm_fractions") != NULL && parse_variable_mass(&ps, data) != 0) {
        goto error;
    }
    return data;

error:
    if (data != NULL) {
        free(data->vm_at); /* NULL unless the vm_* records were parsed */
    }
    free(storage);
    return NULL;
}

fv_vehicle_data *fv_vehicle_data_read(const char *resource_dir, char *error, size_t error_size)
{
    char path[FV_MAX_STRING + 64];
    struct stat info;
#if defined(_WIN32)
    FILE *file;
#endif
    unsigned char *bytes;
    size_t size, got;
    fv_vehicle_data *data;
    if (resource_dir == NULL || resource_dir[0] == '\0') {
        (void)snprintf(error, error_size, "no resource folder: the vehicle data %s cannot be found", FV_VEHICLE_DATA_FILE);
        return NULL;
    }
    if (strlen(resource_dir) >= FV_MAX_STRING) {
        (void)snprintf(error, error_size, "resource folder path too long");
        return NULL;
    }
    (void)snprintf(path, sizeof path, "%s/%s", resource_dir, FV_VEHICLE_DATA_FILE);
#if !defined(_WIN32)
    /* Opened first, then checked by its descriptor (no file swapped in between), non-blocking: a
       FIFO or a "regular" file that would wait (/proc/kmsg) is refused at once, as
       flexvehicle.files and the thrust curve reader do (issue 22). */
    {
        int flags = O_RDONLY | O_NONBLOCK, descriptor;
#if defined(O_CLOEXEC)
        flags |= O_CLOEXEC;
#endif
        descriptor = open(path, flags);
        if (descriptor < 0) {
            (void)snprintf(error, error_size, "vehicle data %s: %s", path, strerror(errno));
            return NULL;
        }
        if (fstat(descriptor, &info) != 0 || !S_ISREG(info.st_mode)) {
            (void)close(descriptor);
            (void)snprintf(error, error_size, "vehicle data %s is not a regular file", path);
            return NULL;
        }
        if (info.st_size < 0 || (long long)info.st_size > (long long)FV_VEHICLE_MAX_DATA_BYTES) {
            (void)close(descriptor);
            (void)snprintf(error, error_size, "vehicle data %s: %lld bytes, more than the %ld accepted", path,
                           (long long)info.st_size, FV_VEHICLE_MAX_DATA_BYTES);
            return NULL;
        }
        size = (size_t)info.st_size;
        bytes = (unsigned char *)malloc(size + 1u);
        if (bytes == NULL) {
            (void)close(descriptor);
            (void)snprintf(error, error_size, "vehicle data %s: out of memory", path);
            return NULL;
        }
        got = 0;
        for (;;) { /* up to one byte more than the size: a file that grew is refused */
            ssize_t n = read(descriptor, bytes + got, size + 1u - got);
            if (n < 0 && errno == EINTR) {
                continue;
            }
            if (n < 0) {
                const int reason = errno;
                (void)close(descriptor);
                free(bytes);
                if (reason == EAGAIN || reason == EWOULDBLOCK) {
                    (void)snprintf(error, error_size, "vehicle data %s: cannot be read without waiting (not a plain file)",
                                   path);
                } else {
                    (void)snprintf(error, error_size, "vehicle data %s: %s", path, strerror(reason));
                }
                return NULL;
            }
            got += (size_t)n;
            if (n == 0 || got == size + 1u) {
                break;
            }
        }
        (void)close(descriptor);
    }
#else
    if (stat(path, &info) != 0) {
        (void)snprintf(error, error_size, "vehicle data %s: %s", path, strerror(errno));
        return NULL;
    }
    if (!S_ISREG(info.st_mode)) {
        (void)snprintf(error, error_size, "vehicle data %s is not a regular file", path);
        return NULL;
    }
    if (info.st_size < 0 || (long long)info.st_size > (long long)FV_VEHICLE_MAX_DATA_BYTES) {
        (void)snprintf(error, error_size, "vehicle data %s: %lld bytes, more than the %ld accepted", path,
                       (long long)info.st_size, FV_VEHICLE_MAX_DATA_BYTES);
        return NULL;
    }
    size = (size_t)info.st_size;
    file = fopen(path, "rb");
    if (file == NULL) {
        (void)snprintf(error, error_size, "vehicle data %s: %s", path, strerror(errno));
        return NULL;
    }
    bytes = (unsigned char *)malloc(size + 1u);
    if (bytes == NULL) {
        fclose(file);
        (void)snprintf(error, error_size, "vehicle data %s: out of memory", path);
        return NULL;
    }
    got = fread(bytes, 1, size + 1u, file);
    fclose(file);
#endif
    if (got != size) {
        free(bytes);
        (void)snprintf(error, error_size, "vehicle data %s changed while it was read", path);
        return NULL;
    }
    data = fv_vehicle_data_parse(bytes, size, error, error_size);
    free(bytes);
    return data;
}

void fv_vehicle_data_free(fv_vehicle_data *data)
{
    if (data != NULL) {
        free(data->vm_at);
        free(data->storage);
    }
}
