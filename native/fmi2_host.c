/*
 * fmi2_host.c -- a plain C FMI 2.0 co-simulation host for the tests and the benchmark.
 *
 * Usage: fmi2_host PLAN   (PLAN: a text file of commands, one per line; '-' reads stdin)
 *
 * It dlopen's each FMU's binaries/linux64/<id>.so and calls the standard functions, nothing
 * else (no Python, no finalizePythonInterpreter), like any native FMI tool. Every call prints
 * one line "<call> <slot> <status>" to stdout; every log message the FMU sends prints
 * "log <instance>|<status>|<category or (null)>|<message>". Commands (slots are small integers,
 * one instance each; string arguments run to the end of the line):
 *
 *   library <slot> <path of the .so>        guid <slot> <guid>
 *   resources <slot> <fmuResourceLocation>  instantiate <slot> <instance name>   (logging on)
 *   quiet <slot>                            (the next instantiate has logging off)
 *   setup <slot> <start>  enter <slot>  exit <slot>  terminate <slot>  free <slot>  reset <slot>
 *   setr|seti|setb <slot> <vr> <value>      getr|geti|getb <slot> <vr>  (prints "value <v>")
 *   step <slot> <t> <h>                     unload <slot>  (dlclose)
 *   loop <slot> <n> <h>                     n doSteps of h from 0 (timed: prints "loop_s <wall s>"
 *                                           and "loop_cpu_s <process CPU s>")
 *   param <slot> R|I|B <vr> <value>         (set before setup by "run")
 *   conn R|B <from slot> <vr> <to slot> <vr>
 *   order <slot>...   reread <slot>   record <slot> R|B <vr>   limit <slot> <vr> <vr> <rad>
 *   run <start> <stop> <h> <record every n steps>
 *   getstate|setstate|freestate|statesize <slot> <k>   (FMU state k of the slot, NULL at first;
 *                                           "value <1 if state k is not NULL afterwards>")
 *   copystate <slot> <from k> <to k>        (a host keeping a copy of the pointer)
 *   sets <slot> <vr> <hex bytes>            (fmi2SetString of those bytes)
 *   rss <slot>                              ("rss_kb <resident set size in kB>")
 *   trim <slot>                             (malloc_trim(0): give the allocator's free memory
 *                                           back, so that "rss" then counts what is still used)
 *   cycles <slot> <n> [run]                 (n times: instantiate, free; with "run" also setup 0,
 *                                           enter, exit, step 0 of 0.001 and terminate between;
 *                                           prints "cycles <slot> <0, or the first status worse
 *                                           than fmi2Warning, -1 for a failed instantiate>")
 *
 * "run" is a fixed-step Gauss-Seidel master like flexcosim's (flexcosim.master): parameters,
 * setupExperiment(start, stop), enterInitializationMode; the connections propagated once per
 * component; exitInitializationMode; then per step the inputs are set in "order" (the
 * outputs of a "reread" component read again after its inputs are set), every component
 * steps, and "record" rows are printed as "row t v1 v2 ..." with %.17g (exact doubles).
 * It stops at |angle| > limit like flexcosim's AngleLimit. Exit status 0, or 1 on a failed call
 * during "run"/"loop", 2 on a bad plan.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <malloc.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

typedef void *fmi2Component;
typedef unsigned int fmi2ValueReference;
typedef int fmi2Status;
typedef void (*Logger)(void *, const char *, int, const char *, const char *, ...);
typedef struct {
    Logger logger;
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, int);
    void *componentEnvironment;
} Callbacks;

typedef struct {
    void *library;
    char guid[128], resources[4096], name[256];
    int quiet;
    fmi2Component c;
    fmi2Component (*instantiate)(const char *, int, const char *, const char *, const Callbacks *, int, int);
    void (*free_instance)(fmi2Component);
    fmi2Status (*setup)(fmi2Component, int, double, double, int, double);
    fmi2Status (*enter)(fmi2Component), (*exit)(fmi2Component), (*terminate)(fmi2Component), (*reset)(fmi2Component);
    fmi2Status (*get_real)(fmi2Component, const fmi2ValueReference *, size_t, double *);
    fmi2Status (*get_integer)(fmi2Component, const fmi2ValueReference *, size_t, int *);
    fmi2Status (*get_boolean)(fmi2Component, const fmi2ValueReference *, size_t, int *);
    fmi2Status (*set_real)(fmi2Component, const fmi2ValueReference *, size_t, const double *);
    fmi2Status (*set_integer)(fmi2Component, const fmi2ValueReference *, size_t, const int *);
    fmi2Status (*set_boolean)(fmi2Component, const fmi2ValueReference *, size_t, const int *);
    fmi2Status (*do_step)(fmi2Component, double, double, int);
    void *states[8];
} Slot;

#define MAX_SLOTS 16
#define MAX_ITEMS 256
static Slot slots[MAX_SLOTS];
typedef struct { int slot; char type; fmi2ValueReference vr; double value; } Item;
typedef struct { char type; int from; fmi2ValueReference from_vr; int to; fmi2ValueReference to_vr; double value; } Conn;
static Item params[MAX_ITEMS], records[MAX_ITEMS];
static Conn conns[MAX_ITEMS];
static int n_params, n_records, n_conns, order[MAX_SLOTS], n_order, reread[MAX_SLOTS];
static int limit_slot = -1;
static fmi2ValueReference limit_vr[2];
static double limit_rad;

static void logger(void *env, const char *instance, int status, const char *category, const char *format, ...)
{
    char message[8192];
    va_list args;
    char *p;
    (void)env;
    va_start(args, format);
    vsnprintf(message, sizeof message, format ? format : "", args);
    va_end(args);
    for (p = message; *p; p++) if (*p == '\n') *p = ' ';
    printf("log %s|%d|%s|%s\n", instance ? instance : "(null)", status, category ? category : "(null)", message);
    fflush(stdout);
}

static const Callbacks callbacks = {logger, calloc, free, NULL, NULL};

static void fail(const char *format, ...)
{
    va_list args;
    va_start(args, format);
    fputs("fmi2_host: ", stderr);
    vfprintf(stderr, format, args);
    fputc('\n', stderr);
    va_end(args);
    exit(2);
}

static void *need(void *library, const char *name)
{
    void *f = dlsym(library, name);
    if (f == NULL) fail("%s not found: %s", name, dlerror());
    return f;
}

static void load(Slot *s, const char *path)
{
    s->library = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (s->library == NULL) { printf("library failed %s\n", dlerror()); fflush(stdout); exit(3); }
    s->instantiate = need(s->library, "fmi2Instantiate");
    s->free_instance = need(s->library, "fmi2FreeInstance");
    s->setup = need(s->library, "fmi2SetupExperiment");
    s->enter = need(s->library, "fmi2EnterInitializationMode");
    s->exit = need(s->library, "fmi2ExitInitializationMode");
    s->terminate = need(s->library, "fmi2Terminate");
    s->reset = need(s->library, "fmi2Reset");
    s->get_real = need(s->library, "fmi2GetReal");
    s->get_integer = need(s->library, "fmi2GetInteger");
    s->get_boolean = need(s->library, "fmi2GetBoolean");
    s->set_real = need(s->library, "fmi2SetReal");
    s->set_integer = need(s->library, "fmi2SetInteger");
    s->set_boolean = need(s->library, "fmi2SetBoolean");
    s->do_step = need(s->library, "fmi2DoStep");
}

static int checked(const char *call, int slot, fmi2Status status)
{
    if (status > 1) {
        fprintf(stderr, "fmi2_host: %s of slot %d returned %d\n", call, slot, status);
        exit(1);
    }
    return status;
}

static double get_value(int slot, char type, fmi2ValueReference vr)
{
    Slot *s = &slots[slot];
    if (type == 'R') { double v; checked("fmi2GetReal", slot, s->get_real(s->c, &vr, 1, &v)); return v; }
    if (type == 'I') { int v; checked("fmi2GetInteger", slot, s->get_integer(s->c, &vr, 1, &v)); return v; }
    { int v; checked("fmi2GetBoolean", slot, s->get_boolean(s->c, &vr, 1, &v)); return v ? 1.0 : 0.0; }
}

static void set_value(int slot, char type, fmi2ValueReference vr, double value)
{
    Slot *s = &slots[slot];
    if (type == 'R') checked("fmi2SetReal", slot, s->set_real(s->c, &vr, 1, &value));
    else if (type == 'I') { int v = (int)value; checked("fmi2SetInteger", slot, s->set_integer(s->c, &vr, 1, &v)); }
    else { int v = value != 0.0; checked("fmi2SetBoolean", slot, s->set_boolean(s->c, &vr, 1, &v)); }
}

/* Read the connected outputs of `slot` (flexcosim's reader: one value per connection source). */
static void read_outputs(int slot)
{
    int i;
    for (i = 0; i < n_conns; i++)
        if (conns[i].from == slot) conns[i].value = get_value(slot, conns[i].type, conns[i].from_vr);
}

static void exchange(void)
{
    int k, i;
    for (k = 0; k < n_order; k++) {
        int slot = order[k], any = 0;
        for (i = 0; i < n_conns; i++)
            if (conns[i].to == slot) {
                /* the value of the connection with the same source, as read last */
                set_value(slot, conns[i].type, conns[i].to_vr, conns[i].value);
                any = 1;
            }
        if (any && reread[slot]) read_outputs(slot);
    }
}

/* Several connections may start at one output: keep their values equal after a read. */
static void read_all(int post_step_only)
{
    int k;
    for (k = 0; k < n_order; k++)
        if (!post_step_only || !reread[order[k]]) read_outputs(order[k]);
}

static int non_finite(void)
{
    int i;
    for (i = 0; i < n_conns; i++) if (!isfinite(conns[i].value)) return 1;
    return 0;
}

static int over_limit(void)
{
    int i;
    if (limit_slot < 0) return 0;
    for (i = 0; i < 2; i++) {
        double v = get_value(limit_slot, 'R', limit_vr[i]);
        if (!isfinite(v) || fabs(v) > limit_rad) return 1;
    }
    return 0;
}

static void record_row(double t)
{
    int i;
    printf("row %.17g", t);
    for (i = 0; i < n_records; i++) printf(" %.17g", get_value(records[i].slot, records[i].type, records[i].vr));
    printf("\n");
}

/* The shortest decimal p / 10^k that reads back as x (Python's repr), k <= 15. */
static void decimal_of(double x, long long *p, int *k)
{
    double scale = 1.0;
    for (*k = 0; *k <= 15; (*k)++, scale *= 10.0) {
        *p = llround(x * scale);
        if ((double)*p / scale == x) return;
    }
    fail("time %.17g is not a short decimal", x);
}

/* Grid time t_n = start + n h as flexvehicle.timegrid.grid_times makes it: the double nearest the
 * exact decimal value (one correctly rounded division), so the C host's time points are the
 * same floats as flexcosim's. */
static double grid_time(double start, double h, int n)
{
    long long ph, ps, numerator;
    int kh, ks, k;
    double denominator = 1.0;
    decimal_of(h, &ph, &kh);
    decimal_of(start, &ps, &ks);
    k = kh > ks ? kh : ks;
    for (; kh < k; kh++) ph *= 10;
    for (; ks < k; ks++) ps *= 10;
    for (; k > 0; k--) denominator *= 10.0;
    numerator = ps + (long long)n * ph;
    return (double)numerator / denominator;
}

static void run(double start, double stop, double h, int every)
{
    int k, i, n, n_steps = (int)lround((stop - start) / h), reason = 0;
    for (k = 0; k < n_order; k++) {
        int slot = order[k];
        (void)slot;
    }
    /* parameters, setup, enter: in slot order (the SSD's component order) */
    for (k = 0; k < MAX_SLOTS; k++) {
        Slot *s = &slots[k];
        if (s->c == NULL) continue;
        for (i = 0; i < n_params; i++) if (params[i].slot == k) set_value(k, params[i].type, params[i].vr, params[i].value);
        checked("fmi2SetupExperiment", k, s->setup(s->c, 0, 0.0, start, 1, stop));
        checked("fmi2EnterInitializationMode", k, s->enter(s->c));
    }
    for (k = 0; k < n_order; k++) { read_all(0); exchange(); }
    for (k = 0; k < MAX_SLOTS; k++)
        if (slots[k].c) checked("fmi2ExitInitializationMode", k, slots[k].exit(slots[k].c));
    read_all(0);
    reason = non_finite();
    if (!reason) { exchange(); reason = non_finite() || over_limit(); }
    record_row(start);
    for (n = 1; n <= n_steps && !reason; n++) {
        double t_start = grid_time(start, h, n - 1), t = grid_time(start, h, n);
        for (k = 0; k < n_order; k++) {
            Slot *s = &slots[order[k]];
            checked("fmi2DoStep", order[k], s->do_step(s->c, t_start, t - t_start, 1));
        }
        read_all(1);
        reason = non_finite();
        if (!reason) { exchange(); reason = non_finite() || over_limit(); }
        if (reason || n % every == 0 || n == n_steps) record_row(t);
    }
    printf("end %s\n", reason ? "stopped" : "reached");
}

static int slot_of(const char *text)
{
    int slot = atoi(text);
    if (slot < 0 || slot >= MAX_SLOTS) fail("bad slot %s", text);
    return slot;
}

int main(int argc, char **argv)
{
    FILE *plan;
    char line[8192];
    if (argc != 2) fail("usage: fmi2_host PLAN");
    plan = strcmp(argv[1], "-") == 0 ? stdin : fopen(argv[1], "r");
    if (plan == NULL) fail("cannot open %s", argv[1]);
    setvbuf(stdout, NULL, _IOLBF, 0);
    while (fgets(line, sizeof line, plan)) {
        char command[32], rest[8192] = "";
        int slot = 0, consumed = 0;
        Slot *s;
        fmi2ValueReference vr;
        double a, b;
        line[strcspn(line, "\r\n")] = '\0';
        if (line[0] == '#' || sscanf(line, "%31s%n", command, &consumed) < 1) continue;
        if (strcmp(command, "run") == 0) {
            double start, stop, h; int every;
            if (sscanf(line + consumed, "%lf %lf %lf %d", &start, &stop, &h, &every) != 4) fail("bad run");
            run(start, stop, h, every);
            continue;
        }
        if (strcmp(command, "conn") == 0) {
            Conn *c = &conns[n_conns++];
            if (sscanf(line + consumed, " %c %d %u %d %u", &c->type, &c->from, &c->from_vr, &c->to, &c->to_vr) != 5) fail("bad conn");
            continue;
        }
        if (strcmp(command, "order") == 0) {
            char *p = line + consumed, *end;
            for (;;) { long v = strtol(p, &end, 10); if (end == p) break; order[n_order++] = (int)v; p = end; }
            continue;
        }
        {
            int used = 0;
            if (sscanf(line + consumed, "%d%n", &slot, &used) < 1) fail("bad line: %s", line);
            slot = slot_of(line + consumed);
            consumed += used;
            while (line[consumed] == ' ') consumed++;
            snprintf(rest, sizeof rest, "%s", line + consumed);
        }
        s = &slots[slot];
        if (strcmp(command, "library") == 0) load(s, rest);
        else if (strcmp(command, "guid") == 0) snprintf(s->guid, sizeof s->guid, "%s", rest);
        else if (strcmp(command, "resources") == 0) snprintf(s->resources, sizeof s->resources, "%s", rest);
        else if (strcmp(command, "quiet") == 0) s->quiet = 1;
        else if (strcmp(command, "instantiate") == 0) {
            snprintf(s->name, sizeof s->name, "%s", rest);
            s->c = s->instantiate(s->name, 1, s->guid, s->resources, &callbacks, 0, !s->quiet);
            printf("instantiate %d %s\n", slot, s->c ? "ok" : "null");
        }
        else if (strcmp(command, "setup") == 0) printf("setup %d %d\n", slot, s->setup(s->c, 0, 0.0, atof(rest), 0, 0.0));
        else if (strcmp(command, "enter") == 0) printf("enter %d %d\n", slot, s->enter(s->c));
        else if (strcmp(command, "exit") == 0) printf("exit %d %d\n", slot, s->exit(s->c));
        else if (strcmp(command, "terminate") == 0) printf("terminate %d %d\n", slot, s->terminate(s->c));
        else if (strcmp(command, "reset") == 0) printf("reset %d %d\n", slot, s->reset(s->c));
        else if (strcmp(command, "free") == 0) { s->free_instance(s->c); s->c = NULL; printf("free %d 0\n", slot); }
        else if (strcmp(command, "getstate") == 0 || strcmp(command, "setstate") == 0
                 || strcmp(command, "freestate") == 0 || strcmp(command, "statesize") == 0
                 || strcmp(command, "copystate") == 0) {
            int k = atoi(rest), to = 0, status = 0;
            size_t size = 0;
            if (k < 0 || k >= 8) fail("bad state %s", rest);
            if (command[0] == 'g') status = ((fmi2Status (*)(fmi2Component, void **))need(s->library, "fmi2GetFMUstate"))(s->c, &s->states[k]);
            else if (command[0] == 's' && command[1] == 'e') status = ((fmi2Status (*)(fmi2Component, void *))need(s->library, "fmi2SetFMUstate"))(s->c, s->states[k]);
            else if (command[0] == 'f') status = ((fmi2Status (*)(fmi2Component, void **))need(s->library, "fmi2FreeFMUstate"))(s->c, &s->states[k]);
            else if (command[0] == 's') status = ((fmi2Status (*)(fmi2Component, void *, size_t *))need(s->library, "fmi2SerializedFMUstateSize"))(s->c, s->states[k], &size);
            else { if (sscanf(rest, "%d %d", &k, &to) != 2 || to < 0 || to >= 8) fail("bad copystate"); s->states[to] = s->states[k]; k = to; }
            printf("%s %d %d\nvalue %d\n", command, slot, status, s->states[k] != NULL);
        } else if (strcmp(command, "sets") == 0) {
            char bytes[4096], *hex;
            size_t n = 0;
            int status;
            if (sscanf(rest, "%u", &vr) != 1 || (hex = strchr(rest, ' ')) == NULL) fail("bad sets");
            for (hex++; hex[0] && hex[1] && n + 1 < sizeof bytes; hex += 2) { unsigned v; sscanf(hex, "%2x", &v); bytes[n++] = (char)v; }
            bytes[n] = '\0';
            {
                const char *values[1] = {bytes};
                status = ((fmi2Status (*)(fmi2Component, const fmi2ValueReference *, size_t, const char *const *))
                          need(s->library, "fmi2SetString"))(s->c, &vr, 1, values);
            }
            printf("sets %d %d\n", slot, status);
        } else if (strcmp(command, "rss") == 0) {
            FILE *status_file = fopen("/proc/self/status", "r");
            char text[256];
            long kb = -1;
            while (status_file && fgets(text, sizeof text, status_file))
                if (strncmp(text, "VmRSS:", 6) == 0) kb = atol(text + 6);
            if (status_file) fclose(status_file);
            printf("rss_kb %ld\n", kb);
        }
        else if (strcmp(command, "trim") == 0) { malloc_trim(0); printf("trim %d 0\n", slot); }
        else if (strcmp(command, "cycles") == 0) {
            int n = atoi(rest), k, status = 0, full = strstr(rest, "run") != NULL;
            for (k = 0; k < n && status == 0; k++) {
                s->c = s->instantiate(s->name[0] ? s->name : "cycle", 1, s->guid, s->resources, &callbacks, 0, !s->quiet);
                if (s->c == NULL) { status = -1; break; }
                if (full && ((status = s->setup(s->c, 0, 0.0, 0.0, 0, 0.0)) > 1 || (status = s->enter(s->c)) > 1
                             || (status = s->exit(s->c)) > 1 || (status = s->do_step(s->c, 0.0, 0.001, 1)) > 1
                             || (status = s->terminate(s->c)) > 1)) {}
                else status = 0;
                s->free_instance(s->c);
                s->c = NULL;
            }
            printf("cycles %d %d\n", slot, status);
        }
        else if (strcmp(command, "unload") == 0) { printf("unload %d %d\n", slot, dlclose(s->library)); s->library = NULL; }
        else if (strcmp(command, "step") == 0) {
            if (sscanf(rest, "%lf %lf", &a, &b) != 2) fail("bad step");
            printf("step %d %d\n", slot, s->do_step(s->c, a, b, 1));
        } else if (strcmp(command, "loop") == 0) {
            int n, k; struct timespec t0, t1, c0, c1;
            if (sscanf(rest, "%d %lf", &n, &b) != 2) fail("bad loop");
            clock_gettime(CLOCK_MONOTONIC, &t0);
            clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &c0);
            for (k = 0; k < n; k++) checked("fmi2DoStep", slot, s->do_step(s->c, k * b, (k + 1) * b - k * b, 1));
            clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &c1);
            clock_gettime(CLOCK_MONOTONIC, &t1);
            printf("loop_s %.9f\n", (t1.tv_sec - t0.tv_sec) + 1e-9 * (t1.tv_nsec - t0.tv_nsec));
            printf("loop_cpu_s %.9f\n", (c1.tv_sec - c0.tv_sec) + 1e-9 * (c1.tv_nsec - c0.tv_nsec));
        } else if (strncmp(command, "set", 3) == 0 || strncmp(command, "get", 3) == 0) {
            char type = command[3];
            int status;
            if (sscanf(rest, "%u %lf", &vr, &a) < 1) fail("bad %s", command);
            if (command[0] == 's') {
                if (type == 'r') status = s->set_real(s->c, &vr, 1, &a);
                else { int v = (int)a; status = (type == 'i' ? s->set_integer : s->set_boolean)(s->c, &vr, 1, &v); }
                printf("%s %d %d\n", command, slot, status);
            } else {
                double v = NAN; int iv = 0;
                if (type == 'r') status = s->get_real(s->c, &vr, 1, &v);
                else { status = (type == 'i' ? s->get_integer : s->get_boolean)(s->c, &vr, 1, &iv); v = iv; }
                printf("%s %d %d\nvalue %.17g\n", command, slot, status, v);
            }
        } else if (strcmp(command, "param") == 0) {
            Item *p = &params[n_params++];
            p->slot = slot;
            if (sscanf(rest, " %c %u %lf", &p->type, &p->vr, &p->value) != 3) fail("bad param");
        } else if (strcmp(command, "record") == 0) {
            Item *r = &records[n_records++];
            r->slot = slot;
            if (sscanf(rest, " %c %u", &r->type, &r->vr) != 2) fail("bad record");
        } else if (strcmp(command, "reread") == 0) reread[slot] = 1;
        else if (strcmp(command, "limit") == 0) {
            limit_slot = slot;
            if (sscanf(rest, "%u %u %lf", &limit_vr[0], &limit_vr[1], &limit_rad) != 3) fail("bad limit");
        } else fail("unknown command %s", command);
    }
    return 0;
}
