/*
 * thrust.c -- thrust curves: vehicle A's motor, CSV `time_s,thrust_N` and RASP `.eng` tables.
 *
 * The C twin of flexvehicle.thrust (ThrustCurve, _read_csv_points, _read_eng_points) and of
 * flexvehicle.files.read_bytes / read_text: the same bounds, the same parsing rules (Python's
 * str.splitlines, the csv module's excel dialect, str.split / str.strip whitespace, float()) and
 * the same one-line messages, so the standalone FMU refuses a file with the words the Python FMU
 * uses. Not reproduced: float() of non-ASCII digits and the csv module's 131072-character field
 * limit (the Python FMU fails on a longer cell with an internal error).
 */
#if !defined(_WIN32) && !defined(_POSIX_C_SOURCE)
#define _POSIX_C_SOURCE 200809L
#endif

#include "thrust.h"
#include "fv_model.h"
#include "pyrepr.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>

/* The same doubles as the Python: no fused multiply-add (GCC does not contract in ISO C mode;
   clang would, within an expression, unless told not to). */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

#if !defined(_WIN32)
#include <fcntl.h>
#include <unistd.h>
#else /* the Windows CRT's names */
#if !defined(S_IFMT) && defined(_S_IFMT)
#define S_IFMT _S_IFMT
#define S_IFREG _S_IFREG
#define S_IFDIR _S_IFDIR
#endif
#endif

#define MIB (1024.0 * 1024.0)

/* ------------------------------------------------------------------------------ curve */
void fv_thrust_curve_vehicle_a(fv_thrust_curve *curve, double thrust_scale, double ignition_time_s)
{
    memset(curve, 0, sizeof *curve);
    curve->is_table = 0;
    curve->n_points = 2;
    curve->constant_thrust_n = FV_VEHICLE_A_THRUST_N;
    curve->start_s = 0.0;
    curve->end_s = FV_VEHICLE_A_BURN_TIME_S;
    curve->thrust_scale = thrust_scale;
    curve->ignition_time_s = ignition_time_s;
}

void fv_thrust_curve_free(fv_thrust_curve *curve)
{
    if (curve == NULL) {
        return;
    }
    free(curve->time_s);
    free(curve->thrust_n);
    curve->time_s = NULL;
    curve->thrust_n = NULL;
}

double fv_thrust_n(const fv_thrust_curve *curve, double t_s, int side)
{
    const double local = t_s - curve->ignition_time_s;
    const double start = curve->start_s, end = curve->end_s;
    size_t low, high, index;
    double t0, t1, f0, f1;

    if (side < 0) {
        if (!(start < local && local <= end)) { /* also NaN */
            return 0.0;
        }
    } else if (side > 0 || !curve->is_table) {
        if (!(start <= local && local < end)) {
            return 0.0;
        }
    } else if (!(start <= local && local <= end)) {
        return 0.0;
    }
    if (!curve->is_table) {
        return curve->thrust_scale * curve->constant_thrust_n;
    }
    /* index = bisect_right(times, local) - 1 */
    low = 0;
    high = curve->n_points;
    while (low < high) {
        size_t middle = low + (high - low) / 2;
        if (local < curve->time_s[middle]) {
            high = middle;
        } else {
            low = middle + 1;
        }
    }
    index = low - 1; /* low >= 1 since local >= times[0] */
    if (index >= curve->n_points - 1) {
        return curve->thrust_scale * curve->thrust_n[curve->n_points - 1];
    }
    t0 = curve->time_s[index];
    t1 = curve->time_s[index + 1];
    f0 = curve->thrust_n[index];
    f1 = curve->thrust_n[index + 1];
    return curve->thrust_scale * ((f1 - f0) / (t1 - t0) * (local - t0) + f0);
}

static uint64_t fnv1a(uint64_t hash, const void *data, size_t length)
{
    const unsigned char *bytes = (const unsigned char *)data;
    size_t i;
    for (i = 0; i < length; ++i) {
        hash ^= bytes[i];
        hash *= UINT64_C(1099511628211);
    }
    return hash;
}

uint64_t fv_thrust_curve_checksum(const fv_thrust_curve *curve)
{
    uint64_t hash = UINT64_C(14695981039346656037);
    hash = fnv1a(hash, &curve->is_table, sizeof curve->is_table);
    hash = fnv1a(hash, &curve->n_points, sizeof curve->n_points);
    if (curve->is_table) {
        hash = fnv1a(hash, curve->time_s, curve->n_points * sizeof(double));
        hash = fnv1a(hash, curve->thrust_n, curve->n_points * sizeof(double));
    } else {
        hash = fnv1a(hash, &curve->constant_thrust_n, sizeof(double));
        hash = fnv1a(hash, &curve->end_s, sizeof(double));
    }
    return hash;
}

/* ------------------------------------------------------------------------------ messages */
/* ------------------------------------------------------------------------------ reading */
#if !defined(_WIN32)
/* flexvehicle.files._kind */
static const char *file_kind(mode_t mode)
{
    if (S_ISDIR(mode)) {
        return "a folder";
    }
#if defined(S_ISFIFO)
    if (S_ISFIFO(mode)) {
        return "a FIFO (named pipe)";
    }
#endif
#if defined(S_ISCHR)
    if (S_ISCHR(mode)) {
        return "a character device";
    }
#endif
#if defined(S_ISBLK)
    if (S_ISBLK(mode)) {
        return "a block device";
    }
#endif
#if defined(S_ISSOCK)
    if (S_ISSOCK(mode)) {
        return "a socket";
    }
#endif
    return "not a regular file";
}
#endif

/* flexvehicle.files.read_bytes(path, what, FV_MAX_THRUST_CURVE_BYTES, missing=" does not exist"):
   *data is malloc'd (NUL-terminated). */
static int read_bounded(const char *path, const char *what, char **data, size_t *length,
                        char *message, size_t size)
{
    const long limit = FV_MAX_THRUST_CURVE_BYTES;
    struct stat info;
    char *buffer = NULL;
    size_t total = 0, capacity;
    int ok = 0;
#if !defined(_WIN32)
    int flags = O_RDONLY | O_NONBLOCK;
    int descriptor;
#if defined(O_CLOEXEC)
    flags |= O_CLOEXEC;
#endif
    descriptor = open(path, flags);
    if (descriptor < 0) {
        if (errno == ENOENT) {
            fv_format(message, size, "%s does not exist", what);
        } else if (errno == EISDIR) {
            fv_format(message, size, "%s: is a folder; only regular files are read", what);
        } else {
            fv_format(message, size, "%s: cannot be read: %s", what, strerror(errno));
        }
        return -1;
    }
    if (fstat(descriptor, &info) != 0) {
        fv_format(message, size, "%s: cannot be read: %s", what, strerror(errno));
        goto finish;
    }
    if (!S_ISREG(info.st_mode)) {
        fv_format(message, size, "%s: is %s; only regular files are read", what, file_kind(info.st_mode));
        goto finish;
    }
    /* The descriptor stays non-blocking (flexvehicle.files switches it back to blocking): reads of
       a regular file never wait anyway, and a "regular" file that would (/proc/kmsg through a
       link named motor.csv) gives EAGAIN here, a message instead of a host that hangs. */
    if ((double)info.st_size > (double)limit) {
        fv_format(message, size, "%s: %.1f MiB is larger than the limit of 16 MiB", what, (double)info.st_size / MIB);
        goto finish;
    }
    capacity = (size_t)info.st_size + 1;
    buffer = (char *)malloc(capacity + 1);
    if (buffer == NULL) {
        fv_format(message, size, "%s: cannot be read: out of memory", what);
        goto finish;
    }
    while (total <= (size_t)limit) {
        size_t want = (size_t)limit + 1 - total;
        ssize_t got;
        if (want > (size_t)MIB) {
            want = (size_t)MIB;
        }
        if (total + want > capacity) {
            size_t grown = total + want;
            char *bigger = (char *)realloc(buffer, grown + 1);
            if (bigger == NULL) {
                fv_format(message, size, "%s: cannot be read: out of memory", what);
                goto finish;
            }
            buffer = bigger;
            capacity = grown;
        }
        got = read(descriptor, buffer + total, want);
        if (got < 0) {
            if (errno == EINTR) {
                continue;
            }
            if (errno == EAGAIN || errno == EWOULDBLOCK) { /* files.read_bytes: BlockingIOError */
                fv_format(message, size, "%s: cannot be read without waiting (not a plain file)", what);
            } else {
                fv_format(message, size, "%s: cannot be read: %s", what, strerror(errno));
            }
            goto finish;
        }
        if (got == 0) {
            break;
        }
        total += (size_t)got;
    }
    if (total > (size_t)limit) {
        fv_format(message, size, "%s: grew beyond the limit of 16 MiB while read", what);
        goto finish;
    }
    ok = 1;
finish:
    (void)close(descriptor);
#else
    FILE *file;
    if (stat(path, &info) != 0) {
        if (errno == ENOENT) {
            fv_format(message, size, "%s does not exist", what);
        } else {
            fv_format(message, size, "%s: cannot be read: %s", what, strerror(errno));
        }
        return -1;
    }
    if ((info.st_mode & S_IFMT) != S_IFREG) {
        fv_format(message, size, "%s: is %s; only regular files are read", what,
            (info.st_mode & S_IFMT) == S_IFDIR ? "a folder" : "not a regular file");
        return -1;
    }
    if ((double)info.st_size > (double)limit) {
        fv_format(message, size, "%s: %.1f MiB is larger than the limit of 16 MiB", what, (double)info.st_size / MIB);
        return -1;
    }
    file = fopen(path, "rb");
    if (file == NULL) {
        fv_format(message, size, "%s: cannot be read: %s", what, strerror(errno));
        return -1;
    }
    capacity = (size_t)limit + 1;
    buffer = (char *)malloc(capacity + 1);
    if (buffer == NULL) {
        fv_format(message, size, "%s: cannot be read: out of memory", what);
    } else {
        total = fread(buffer, 1, capacity, file);
        if (ferror(file)) {
            fv_format(message, size, "%s: cannot be read: %s", what, strerror(errno));
        } else if (total > (size_t)limit) {
            fv_format(message, size, "%s: grew beyond the limit of 16 MiB while read", what);
        } else {
            ok = 1;
        }
    }
    (void)fclose(file);
#endif
    if (!ok) {
        free(buffer);
        return -1;
    }
    buffer[total] = '\0';
    *data = buffer;
    *length = total;
    return 0;
}

/* ------------------------------------------------------------------------------ text helpers */
typedef struct {
    const char *text;
    size_t length;
} span;

/* Python's str.strip() */
static span strip(span s)
{
    size_t n;
    while (s.length > 0 && (n = fv_space_length(s.text, s.length)) > 0) {
        s.text += n;
        s.length -= n;
    }
    while (s.length > 0) {
        /* find the start of the last character */
        size_t last = s.length - 1;
        while (last > 0 && (((unsigned char)s.text[last]) & 0xC0u) == 0x80u) {
            --last;
        }
        n = fv_space_length(s.text + last, s.length - last);
        if (n == 0 || last + n != s.length) {
            break;
        }
        s.length = last;
    }
    return s;
}

/* Length of the line separator of str.splitlines at text (0 if none). */
static size_t line_break(const char *text, size_t length)
{
    const unsigned char *s = (const unsigned char *)text;
    if (length == 0) {
        return 0;
    }
    if (s[0] == '\r') {
        return (length > 1 && s[1] == '\n') ? 2 : 1;
    }
    if (s[0] == '\n' || s[0] == 0x0B || s[0] == 0x0C || s[0] == 0x1C || s[0] == 0x1D || s[0] == 0x1E) {
        return 1;
    }
    if (length > 1 && s[0] == 0xC2 && s[1] == 0x85) {
        return 2;
    }
    if (length > 2 && s[0] == 0xE2 && s[1] == 0x80 && (s[2] == 0xA8 || s[2] == 0xA9)) {
        return 3;
    }
    return 0;
}

/* Next line of str.splitlines(): returns 0 at the end. */
static int next_line(const char *text, size_t length, size_t *position, span *line)
{
    size_t i = *position, n = 0;
    if (i >= length) {
        return 0;
    }
    while (i < length && (n = line_break(text + i, length - i)) == 0) {
        ++i;
    }
    line->text = text + *position;
    line->length = i - *position;
    *position = i < length ? i + n : length;
    return 1;
}

/* Characters (code points) of UTF-8 text: Python's len() of the decoded string. */
static size_t char_count(const char *text, size_t length)
{
    size_t k, n = 0;
    for (k = 0; k < length; ++k) {
        if (((unsigned char)text[k] & 0xC0u) != 0x80u) {
            ++n;
        }
    }
    return n;
}

/* flexvehicle.limits.shown(text, recognized=True): repr(text), cut to 60 characters
   (57 and "..." when longer), so a message shows at most a short prefix of a file's text. */
static void shown_span(span s, char *out, size_t size)
{
    enum { SHOWN_CHARS = 60 };
    char repr[1024];
    size_t length, k, n = 0;
    fv_repr_string(s.text, s.length, repr, sizeof repr);
    length = strlen(repr);
    if (char_count(repr, length) > SHOWN_CHARS) {
        for (k = 0; k < length; ++k) {
            if (((unsigned char)repr[k] & 0xC0u) != 0x80u && n++ == SHOWN_CHARS - 3) {
                break;
            }
        }
        repr[k] = '\0';
        (void)snprintf(out, size, "%s...", repr);
        return;
    }
    (void)snprintf(out, size, "%s", repr);
}

/* ------------------------------------------------------------------------------ points */
typedef struct {
    double *times, *thrusts;
    size_t n, capacity;
} points;

static int points_add(points *p, double time, double thrust)
{
    if (p->n == p->capacity) {
        size_t grown = p->capacity ? 2 * p->capacity : 64;
        double *times = (double *)realloc(p->times, grown * sizeof(double));
        double *thrusts;
        if (times == NULL) {
            return -1;
        }
        p->times = times;
        thrusts = (double *)realloc(p->thrusts, grown * sizeof(double));
        if (thrusts == NULL) {
            return -1;
        }
        p->thrusts = thrusts;
        p->capacity = grown;
    }
    p->times[p->n] = time;
    p->thrusts[p->n] = thrust;
    ++p->n;
    return 0;
}

/* flexvehicle.thrust._point */
static int parse_point(const char *path, size_t line_number, span time_text, span thrust_text,
                       const points *p, double *time, double *thrust, char *message, size_t size)
{
    const char *names[2] = {"time", "thrust"};
    const char *units[2] = {"s", "N"};
    span texts[2];
    double values[2];
    char text[1024], repr[FV_REPR_SIZE], previous[FV_REPR_SIZE];
    int k;
    texts[0] = time_text;
    texts[1] = thrust_text;
    for (k = 0; k < 2; ++k) {
        span stripped = strip(texts[k]);
        if (fv_parse_float(stripped.text, stripped.length, &values[k]) != 0) {
            shown_span(stripped, text, sizeof text);
            fv_format(message, size, "%s: line %lu: %s %s is not a number", path, (unsigned long)line_number,
                names[k], text);
            return -1;
        }
        if (!(values[k] - values[k] == 0.0) || values[k] < 0.0) { /* NaN, inf or negative */
            fv_repr_double(values[k], repr, sizeof repr);
            fv_format(message, size, "%s: line %lu: %s = %s %s must be finite and >= 0", path,
                (unsigned long)line_number, names[k], repr, units[k]);
            return -1;
        }
    }
    if (p->n > 0 && values[0] <= p->times[p->n - 1]) {
        fv_repr_double(values[0], repr, sizeof repr);
        fv_repr_double(p->times[p->n - 1], previous, sizeof previous);
        fv_format(message, size, "%s: line %lu: time = %s s does not increase (previous %s s)", path,
            (unsigned long)line_number, repr, previous);
        return -1;
    }
    *time = values[0];
    *thrust = values[1];
    return 0;
}

/* ------------------------------------------------------------------------------ CSV */
/* One row of the csv module's reader (excel dialect), cells as spans into row_text. */
typedef struct {
    char *text;          /* the cells' characters, one after the other (NULs are characters too) */
    size_t length, capacity;
    size_t *starts;      /* start and length of each cell in text, in pairs */
    size_t n_cells, capacity_cells;
} csv_row;

static int row_add_char(csv_row *row, char c)
{
    if (row->length + 1 >= row->capacity) {
        size_t grown = row->capacity ? 2 * row->capacity : 256;
        char *bigger = (char *)realloc(row->text, grown);
        if (bigger == NULL) {
            return -1;
        }
        row->text = bigger;
        row->capacity = grown;
    }
    row->text[row->length++] = c;
    return 0;
}

static int row_save_field(csv_row *row, size_t *field_start)
{
    if (row->n_cells == row->capacity_cells) {
        size_t grown = row->capacity_cells ? 2 * row->capacity_cells : 8;
        size_t *bigger = (size_t *)realloc(row->starts, 2 * grown * sizeof(size_t));
        if (bigger == NULL) {
            return -1;
        }
        row->starts = bigger;
        row->capacity_cells = grown;
    }
    row->starts[2 * row->n_cells] = *field_start;
    row->starts[2 * row->n_cells + 1] = row->length - *field_start;
    ++row->n_cells;
    *field_start = row->length;
    return 0;
}

static span row_cell(const csv_row *row, size_t index)
{
    span s;
    s.text = row->text + row->starts[2 * index];
    s.length = row->starts[2 * index + 1];
    return strip(s);
}

enum { START_RECORD, START_FIELD, IN_FIELD, IN_QUOTED_FIELD, QUOTE_IN_QUOTED_FIELD };
#define CSV_EOL (-2)

/* _csv.c parse_process_char for the excel dialect (no escape char, doublequote, not strict) */
static int csv_char(csv_row *row, int *state, size_t *field_start, int c)
{
    switch (*state) {
    case START_RECORD:
        if (c == CSV_EOL) {
            return 0;
        }
        *state = START_FIELD;
        /* fall through */
    case START_FIELD:
        if (c == CSV_EOL) {
            *state = START_RECORD;
            return row_save_field(row, field_start);
        }
        if (c == '"') {
            *state = IN_QUOTED_FIELD;
            return 0;
        }
        if (c == ',') {
            return row_save_field(row, field_start);
        }
        *state = IN_FIELD;
        return row_add_char(row, (char)c);
    case IN_FIELD:
        if (c == CSV_EOL) {
            *state = START_RECORD;
            return row_save_field(row, field_start);
        }
        if (c == ',') {
            *state = START_FIELD;
            return row_save_field(row, field_start);
        }
        return row_add_char(row, (char)c);
    case IN_QUOTED_FIELD:
        if (c == CSV_EOL) {
            return 0;
        }
        if (c == '"') {
            *state = QUOTE_IN_QUOTED_FIELD;
            return 0;
        }
        return row_add_char(row, (char)c);
    default: /* QUOTE_IN_QUOTED_FIELD */
        if (c == '"') {
            *state = IN_QUOTED_FIELD;
            return row_add_char(row, '"');
        }
        if (c == ',') {
            *state = START_FIELD;
            return row_save_field(row, field_start);
        }
        if (c == CSV_EOL) {
            *state = START_RECORD;
            return row_save_field(row, field_start);
        }
        *state = IN_FIELD;
        return row_add_char(row, (char)c);
    }
}

static int ascii_lower_equal(span s, const char *word)
{
    size_t i;
    if (s.length != strlen(word)) {
        return 0;
    }
    for (i = 0; i < s.length; ++i) {
        int c = (unsigned char)s.text[i];
        if (c >= 'A' && c <= 'Z') {
            c += 'a' - 'A';
        }
        if (c != word[i]) {
            return 0;
        }
    }
    return 1;
}

static int csv_header_ok(const csv_row *row)
{
    static const char *const times[] = {"time_s", "time [s]", "t_s", "t [s]"};
    static const char *const thrusts[] = {"thrust_n", "thrust [n]", "force_n", "force [n]"};
    int k, time_ok = 0, thrust_ok = 0;
    if (row->n_cells != 2) {
        return 0;
    }
    for (k = 0; k < 4; ++k) {
        time_ok |= ascii_lower_equal(row_cell(row, 0), times[k]);
        thrust_ok |= ascii_lower_equal(row_cell(row, 1), thrusts[k]);
    }
    return time_ok && thrust_ok;
}

/* Handle one complete row; returns 0, -1 (message set) */
static int csv_row_done(const char *path, size_t row_number, const csv_row *row, int *header_seen,
                        points *p, char *message, size_t size)
{
    size_t k;
    int any = 0;
    for (k = 0; k < row->n_cells; ++k) {
        any |= row_cell(row, k).length > 0;
    }
    if (!any || (row_cell(row, 0).length > 0 && row_cell(row, 0).text[0] == '#')) {
        return 0;
    }
    if (!*header_seen) {
        if (!csv_header_ok(row)) {
            fv_format(message, size, "%s: line %lu: the header must be 'time_s,thrust_N' (it has %lu cells)", path,
                (unsigned long)row_number, (unsigned long)row->n_cells);
            return -1;
        }
        *header_seen = 1;
        return 0;
    }
    if (row->n_cells != 2) {
        fv_format(message, size, "%s: line %lu: %lu cells, expected 2 (time_s,thrust_N)", path,
            (unsigned long)row_number, (unsigned long)row->n_cells);
        return -1;
    }
    {
        double time, thrust;
        if (parse_point(path, row_number, row_cell(row, 0), row_cell(row, 1), p, &time, &thrust, message, size)
            != 0) {
            return -1;
        }
        if (points_add(p, time, thrust) != 0) {
            fv_format(message, size, "%s: out of memory", path);
            return -1;
        }
    }
    return 0;
}

static int read_csv_points(const char *path, const char *text, size_t length, points *p, char *message,
                           size_t size)
{
    csv_row row;
    size_t position = 0, row_number = 0, field_start = 0, i;
    int state = START_RECORD, header_seen = 0, status = 0;
    span line;

    memset(&row, 0, sizeof row);
    for (;;) {
        int have = next_line(text, length, &position, &line);
        if (!have) {
            if (state == IN_QUOTED_FIELD) { /* end of data inside a quoted field: the row ends */
                if (row_save_field(&row, &field_start) != 0) {
                    goto memory;
                }
                ++row_number;
                status = csv_row_done(path, row_number, &row, &header_seen, p, message, size);
            }
            break;
        }
        for (i = 0; i < line.length; ++i) {
            if (csv_char(&row, &state, &field_start, (unsigned char)line.text[i]) != 0) {
                goto memory;
            }
        }
        if (csv_char(&row, &state, &field_start, CSV_EOL) != 0) {
            goto memory;
        }
        if (state == START_RECORD) {
            ++row_number;
            status = csv_row_done(path, row_number, &row, &header_seen, p, message, size);
            if (status != 0) {
                goto done;
            }
            row.length = 0;
            row.n_cells = 0;
            field_start = 0;
        }
    }
    if (status == 0 && !header_seen) {
        fv_format(message, size, "%s: no header 'time_s,thrust_N' (empty file)", path);
        status = -1;
    } else if (status == 0 && p->n < 2) {
        fv_format(message, size, "%s: a thrust curve needs at least 2 points, got %lu", path, (unsigned long)p->n);
        status = -1;
    }
    goto done;
memory:
    fv_format(message, size, "%s: out of memory", path);
    status = -1;
done:
    free(row.text);
    free(row.starts);
    return status;
}

/* ------------------------------------------------------------------------------ RASP .eng */
#define ENG_FIELDS 8

/* line.split(";", 1)[0].split(): up to ENG_FIELDS spans, returns the number of fields */
static size_t eng_fields(span line, span *fields)
{
    size_t i = 0, count = 0, n;
    const char *semicolon = memchr(line.text, ';', line.length);
    size_t length = semicolon ? (size_t)(semicolon - line.text) : line.length;
    while (i < length) {
        size_t start;
        while (i < length && (n = fv_space_length(line.text + i, length - i)) > 0) {
            i += n;
        }
        if (i >= length) {
            break;
        }
        start = i;
        while (i < length && fv_space_length(line.text + i, length - i) == 0) {
            ++i;
        }
        if (count < ENG_FIELDS) {
            fields[count].text = line.text + start;
            fields[count].length = i - start;
        }
        ++count;
    }
    return count;
}

static int read_eng_points(const char *path, const char *text, size_t length, points *p, char *message,
                           size_t size)
{
    static const struct {
        int index;
        const char *name;
    } numbers[4] = {{1, "diameter_mm"}, {2, "length_mm"}, {4, "propellant_kg"}, {5, "total_kg"}};
    size_t position = 0, line_number = 0, count;
    int header_seen = 0, k;
    span line, fields[ENG_FIELDS];

    while (next_line(text, length, &position, &line)) {
        ++line_number;
        count = eng_fields(line, fields);
        if (count == 0) {
            continue;
        }
        if (!header_seen) {
            if (count != 7) {
                fv_format(message, size,
                    "%s: line %lu: RASP header has %lu fields, expected 7 (name diameter_mm length_mm delays "
                    "propellant_kg total_kg manufacturer)",
                    path, (unsigned long)line_number, (unsigned long)count);
                return -1;
            }
            for (k = 0; k < 4; ++k) {
                double ignored;
                span field = fields[numbers[k].index];
                if (fv_parse_float(field.text, field.length, &ignored) != 0) {
                    size_t n_chars = char_count(field.text, field.length);
                    fv_format(message, size, "%s: line %lu: header %s = a string of %lu character%s is not a number",
                        path, (unsigned long)line_number, numbers[k].name, (unsigned long)n_chars,
                        n_chars == 1 ? "" : "s");
                    return -1;
                }
            }
            header_seen = 1;
            continue;
        }
        if (count != 2) {
            fv_format(message, size, "%s: line %lu: %lu fields, expected 2 (time thrust)", path,
                (unsigned long)line_number, (unsigned long)count);
            return -1;
        }
        {
            double time, thrust;
            if (parse_point(path, line_number, fields[0], fields[1], p, &time, &thrust, message, size) != 0) {
                return -1;
            }
            if (points_add(p, time, thrust) != 0) {
                fv_format(message, size, "%s: out of memory", path);
                return -1;
            }
        }
    }
    if (!header_seen) {
        fv_format(message, size, "%s: no RASP header line (empty file)", path);
        return -1;
    }
    if (p->n == 0) {
        fv_format(message, size, "%s: no data points after the header", path);
        return -1;
    }
    if (p->times[0] > 0.0) { /* the implicit ignition point (0 s, 0 N) */
        if (points_add(p, 0.0, 0.0) != 0) {
            fv_format(message, size, "%s: out of memory", path);
            return -1;
        }
        memmove(p->times + 1, p->times, (p->n - 1) * sizeof(double));
        memmove(p->thrusts + 1, p->thrusts, (p->n - 1) * sizeof(double));
        p->times[0] = 0.0;
        p->thrusts[0] = 0.0;
    }
    if (p->n < 2) {
        fv_format(message, size, "%s: a thrust curve needs at least 2 points, got %lu", path, (unsigned long)p->n);
        return -1;
    }
    return 0;
}

/* ------------------------------------------------------------------------------ file */
int fv_thrust_curve_read_file(const char *path, fv_thrust_curve *curve, char *message, size_t message_size)
{
    const char *name = strrchr(path, '/');
    const char *dot;
    size_t name_length;
    char *what, *data = NULL;
    size_t length = 0, invalid, path_length = strlen(path);
    const char *text;
    int is_csv, status;
    points p;

    name = name ? name + 1 : path;
    name_length = strlen(name);
    dot = strrchr(name, '.');
    what = (char *)malloc(path_length * 4 + 64);
    if (what == NULL) {
        fv_format(message, message_size, "thrust curve file: out of memory");
        return -1;
    }
    memcpy(what, "thrust curve file ", 18);
    fv_repr_string(path, path_length, what + 18, path_length * 4 + 40);
    /* Path.suffix: from the last dot of the name, unless the name starts or ends with it */
    if (dot == NULL || dot == name || (size_t)(dot - name) == name_length - 1) {
        dot = name + name_length;
    }
    {
        span suffix;
        suffix.text = dot;
        suffix.length = strlen(dot);
        is_csv = ascii_lower_equal(suffix, ".csv");
        if (!is_csv && !ascii_lower_equal(suffix, ".eng")) {
            char repr[256];
            fv_repr_string(suffix.text, suffix.length, repr, sizeof repr);
            fv_format(message, message_size, "%s: unknown suffix %s (expected .csv or .eng)", what, repr);
            free(what);
            return -1;
        }
    }
    if (read_bounded(path, what, &data, &length, message, message_size) != 0) {
        free(what);
        return -1;
    }
    text = data;
    if (length >= 3 && (unsigned char)data[0] == 0xEF && (unsigned char)data[1] == 0xBB
        && (unsigned char)data[2] == 0xBF) {
        text += 3;
        length -= 3;
    }
    invalid = fv_utf8_invalid_at(text, length);
    if (invalid != length) {
        fv_format(message, message_size, "%s: cannot be read as utf-8-sig text (byte %lu)", what, (unsigned long)invalid);
        free(what);
        free(data);
        return -1;
    }
    memset(&p, 0, sizeof p);
    status = is_csv ? read_csv_points(path, text, length, &p, message, message_size)
                    : read_eng_points(path, text, length, &p, message, message_size);
    free(what);
    free(data);
    if (status != 0) {
        free(p.times);
        free(p.thrusts);
        return -1;
    }
    memset(curve, 0, sizeof *curve);
    curve->is_table = 1;
    curve->n_points = p.n;
    curve->time_s = p.times;
    curve->thrust_n = p.thrusts;
    curve->start_s = p.times[0];
    curve->end_s = p.times[p.n - 1];
    curve->thrust_scale = 1.0;
    curve->ignition_time_s = 0.0;
    return 0;
}
