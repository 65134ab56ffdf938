/*
 * fmi2_python_shim.c -- the native layer in front of pythonfmu's FMI 2.0 library.
 *
 * build.py compiles this file once per FMU (nothing in it is FMU-specific) and ships it as
 * binaries/linux64/<modelIdentifier>.so, with pythonfmu's own library in the FMU's resources as
 * resources/linux64/<modelIdentifier>.pythonfmu (outside binaries/: that library cannot be
 * loaded before a libpython is, so no host or checker must take it for a platform binary).
 * Every FMI 2.0 co-simulation function is exported here and forwarded to that library. The layer adds what pythonfmu 0.7.0 lacks
 * in a native (non-Python) host:
 *
 *  1. A Python. On the first fmi2Instantiate of a process without a running interpreter it
 *     picks one: $FLEXVEHICLE_PYTHON (if set, the only candidate), else the interpreter
 *     recorded at build time, else python3 on PATH. Each candidate is asked, in a
 *     subprocess, for its version, sys.path, prefixes and shared libpython, and whether the
 *     modules the FMU needs (numpy, scipy) import. The first that passes is loaded
 *     (dlopen RTLD_GLOBAL, so pythonfmu's undefined Py* symbols resolve) and initialized
 *     with that interpreter's program name, home and sys.path, ignoring PYTHON* variables of
 *     the host's environment and without Python's signal handlers (PEP 741's PyInitConfig
 *     where it exists, Python >= 3.14; else Py_SetProgramName/Py_SetPythonHome/
 *     Py_InitializeEx, which exist up to 3.15: no PyConfig struct layout is compiled in). When none passes,
 *     fmi2Instantiate returns NULL with one message listing each candidate and its problem.
 *     In a Python host (an interpreter already runs) nothing is loaded or initialized.
 *  2. Resource locations: every file URI form (file:/p, file:///p, file://localhost/p,
 *     percent-encoding) and plain paths become the absolute path pythonfmu expects.
 *  3. Statuses and categories: the host's logger is wrapped. Every message gets a category
 *     (logStatusWarning/Discard/Error/Fatal, logAll), '%' is escaped (the message is a
 *     printf format for the host) and the message goes to the host of the instance it names
 *     (pythonfmu 0.7.0 logs through the callbacks of the last instance created). A message
 *     of status error logged by the slave during a call makes that call return fmi2Error
 *     (pythonfmu itself can only return fmi2OK, fmi2Discard or fmi2Fatal); a warning makes
 *     fmi2OK fmi2Warning. Errors and warnings reach the host even with logging off; fmi2OK
 *     messages only with logging on (and their category enabled).
 *  4. libcosim: libcosim 0.11.2 runs the initialization calls of its FMUs in worker threads that
 *     do not catch an exception, so an fmi2Error (or fmi2Discard) from any call before the first
 *     fmi2DoStep -- a setter, a getter, fmi2ExitInitializationMode -- aborts the whole process;
 *     only a failed fmi2DoStep is reported (simulate_until returns false). When a libcosim
 *     library is loaded in the process (or $FLEXVEHICLE_DEFER_ERRORS is 1; 0 turns it off),
 *     an error the slave logs, or the layer refuses a call with, before the first fmi2DoStep
 *     is passed on as a warning (same message, saying so) and that call returns fmi2Warning;
 *     the first fmi2DoStep then returns fmi2Error with the message. Other hosts get fmi2Error
 *     at once.
 *  5. Exit: the libraries are made RTLD_NODELETE, so a host's dlclose never unmaps code an
 *     interpreter or a pythonfmu thread still uses, and pythonfmu's interpreter holder is
 *     released (its finalizePythonInterpreter) when the last instance is freed and at exit
 *     before C++ static destructors run -- pythonfmu 0.7.0 otherwise double-frees it from its
 *     library destructor. The interpreter this layer started is never finalized (instances
 *     may still be alive in the host at exit, and finalizing an interpreter that loaded numpy
 *     and scipy under them is unsafe); the process ends with it.
 *
 * Keep this file plain C99 + POSIX (dlopen, posix_spawn), no Python headers: the Python of
 * the target machine is only known at run time.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <langinfo.h>
#include <link.h>
#include <limits.h>
#include <locale.h>
#include <math.h>            /* NAN only: the layer links no libm */
#include <poll.h>
#include <pthread.h>
#include <signal.h>
#include <spawn.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>
#include <wchar.h>

#ifndef SHIM_BUILD_PYTHON            /* the interpreter recorded by build.py */
#define SHIM_BUILD_PYTHON ""
#endif
#ifndef SHIM_REQUIRED_MODULES        /* space-separated modules the slave needs */
#define SHIM_REQUIRED_MODULES "numpy scipy"
#endif
#ifndef SHIM_PYTHON_VARIABLE         /* environment variable naming the interpreter */
#define SHIM_PYTHON_VARIABLE "FLEXVEHICLE_PYTHON"
#endif
#ifndef SHIM_INNER_DIRECTORY         /* pythonfmu's library: <resources>/<directory>/<name>  */
#define SHIM_INNER_DIRECTORY "linux64"  /* with <name> = this library's file name, .so replaced */
#endif                                  /* by the suffix */
#ifndef SHIM_INNER_SUFFIX
#define SHIM_INNER_SUFFIX ".pythonfmu"
#endif

#define EXPORT __attribute__((visibility("default")))

/* ------------------------------------------------------------------ FMI 2.0 types */
typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;
#define fmi2True 1
#define fmi2False 0
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum { fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated } fmi2StatusKind;
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
typedef void *(*fmi2CallbackAllocateMemory)(size_t, size_t);
typedef void (*fmi2CallbackFreeMemory)(void *);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment, fmi2Status);
typedef struct {
    fmi2CallbackLogger logger;
    fmi2CallbackAllocateMemory allocateMemory;
    fmi2CallbackFreeMemory freeMemory;
    fmi2StepFinished stepFinished;
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

/* ------------------------------------------------------------------ pythonfmu's functions */
#define INNER_FUNCTIONS(X) \
    X(fmi2Component, fmi2Instantiate, (fmi2String, fmi2Type, fmi2String, fmi2String, const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean)) \
    X(void, fmi2FreeInstance, (fmi2Component)) \
    X(fmi2Status, fmi2SetDebugLogging, (fmi2Component, fmi2Boolean, size_t, const fmi2String[])) \
    X(fmi2Status, fmi2SetupExperiment, (fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real)) \
    X(fmi2Status, fmi2EnterInitializationMode, (fmi2Component)) \
    X(fmi2Status, fmi2ExitInitializationMode, (fmi2Component)) \
    X(fmi2Status, fmi2Terminate, (fmi2Component)) \
    X(fmi2Status, fmi2Reset, (fmi2Component)) \
    X(fmi2Status, fmi2GetReal, (fmi2Component, const fmi2ValueReference[], size_t, fmi2Real[])) \
    X(fmi2Status, fmi2GetInteger, (fmi2Component, const fmi2ValueReference[], size_t, fmi2Integer[])) \
    X(fmi2Status, fmi2GetBoolean, (fmi2Component, const fmi2ValueReference[], size_t, fmi2Boolean[])) \
    X(fmi2Status, fmi2GetString, (fmi2Component, const fmi2ValueReference[], size_t, fmi2String[])) \
    X(fmi2Status, fmi2SetReal, (fmi2Component, const fmi2ValueReference[], size_t, const fmi2Real[])) \
    X(fmi2Status, fmi2SetInteger, (fmi2Component, const fmi2ValueReference[], size_t, const fmi2Integer[])) \
    X(fmi2Status, fmi2SetBoolean, (fmi2Component, const fmi2ValueReference[], size_t, const fmi2Boolean[])) \
    X(fmi2Status, fmi2SetString, (fmi2Component, const fmi2ValueReference[], size_t, const fmi2String[])) \
    X(fmi2Status, fmi2GetFMUstate, (fmi2Component, fmi2FMUstate *)) \
    X(fmi2Status, fmi2SetFMUstate, (fmi2Component, fmi2FMUstate)) \
    X(fmi2Status, fmi2FreeFMUstate, (fmi2Component, fmi2FMUstate *)) \
    X(fmi2Status, fmi2SerializedFMUstateSize, (fmi2Component, fmi2FMUstate, size_t *)) \
    X(fmi2Status, fmi2SerializeFMUstate, (fmi2Component, fmi2FMUstate, fmi2Byte[], size_t)) \
    X(fmi2Status, fmi2DeSerializeFMUstate, (fmi2Component, const fmi2Byte[], size_t, fmi2FMUstate *)) \
    X(fmi2Status, fmi2GetDirectionalDerivative, (fmi2Component, const fmi2ValueReference[], size_t, const fmi2ValueReference[], size_t, const fmi2Real[], fmi2Real[])) \
    X(fmi2Status, fmi2SetRealInputDerivatives, (fmi2Component, const fmi2ValueReference[], size_t, const fmi2Integer[], const fmi2Real[])) \
    X(fmi2Status, fmi2GetRealOutputDerivatives, (fmi2Component, const fmi2ValueReference[], size_t, const fmi2Integer[], fmi2Real[])) \
    X(fmi2Status, fmi2DoStep, (fmi2Component, fmi2Real, fmi2Real, fmi2Boolean)) \
    X(fmi2Status, fmi2CancelStep, (fmi2Component)) \
    X(fmi2Status, fmi2GetStatus, (fmi2Component, const fmi2StatusKind, fmi2Status *)) \
    X(fmi2Status, fmi2GetRealStatus, (fmi2Component, const fmi2StatusKind, fmi2Real *)) \
    X(fmi2Status, fmi2GetIntegerStatus, (fmi2Component, const fmi2StatusKind, fmi2Integer *)) \
    X(fmi2Status, fmi2GetBooleanStatus, (fmi2Component, const fmi2StatusKind, fmi2Boolean *)) \
    X(fmi2Status, fmi2GetStringStatus, (fmi2Component, const fmi2StatusKind, fmi2String *))

#define DECLARE_POINTER(ret, name, args) ret(*name) args;
static struct { INNER_FUNCTIONS(DECLARE_POINTER) void (*finalizePythonInterpreter)(void); } inner;
#undef DECLARE_POINTER

/* ------------------------------------------------------------------ Python C API (run time) */
typedef int (*py_int_void)(void);
static struct {
    py_int_void Py_IsInitialized;
    void (*Py_InitializeEx)(int);
    void (*Py_SetProgramName)(const wchar_t *);
    void (*Py_SetPythonHome)(const wchar_t *);
    wchar_t *(*Py_DecodeLocale)(const char *, size_t *);
    int (*PyRun_SimpleString)(const char *);
    void *(*PyEval_SaveThread)(void);
    int (*PyGILState_Ensure)(void);
    void (*PyGILState_Release)(int);
    int *Py_IgnoreEnvironmentFlag;
} py;

/* ------------------------------------------------------------------ instances */
typedef struct Instance Instance;
typedef struct {              /* given to pythonfmu; never freed (pythonfmu may keep using it) */
    fmi2CallbackFunctions callbacks;
    Instance *owner;          /* NULL once the instance is freed */
} Wrapped;

struct Instance {
    Instance *next;
    char *name;
    fmi2Component component;  /* pythonfmu's */
    fmi2CallbackFunctions host;
    Wrapped *wrapped;
    int logging_on;
    size_t n_categories;      /* 0: all categories */
    char **categories;
    fmi2Status worst;         /* worst status logged during the current call */
    int fatal;                /* pythonfmu returned fmi2Fatal: it must not be called again */
    int phase;                /* PHASE_*: the FMI 2.0 co-simulation state machine */
    double start_time;        /* of fmi2SetupExperiment (0 by default) */
    double next_time;         /* the currentCommunicationPoint the next doStep must give (NAN: any) */
    fmi2FMUstate *states;     /* the FMU states this instance handed out and has not freed, */
    double *state_times;      /* with the time each was taken at */
    size_t n_states, capacity_states;
    char *resources;          /* the resources folder pythonfmu added to sys.path */
    int defer_errors;         /* libcosim: errors before the first doStep are warnings (item 4) */
    int stepped;              /* fmi2DoStep was called (since instantiate or reset) */
    char *deferred;           /* the first error deferred to the first doStep */
};
enum { PHASE_INSTANTIATED, PHASE_INITIALIZATION, PHASE_INITIALIZED, PHASE_TERMINATED };

static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;   /* instances, inner, py */
static Instance *instances;
static int n_instances;
static int inner_loaded;
static int started_python;       /* this copy of the layer initialized the interpreter */
static int exit_handler_registered;
static __thread Instance *current; /* the instance whose call is running on this thread */

static const char *status_category(fmi2Status status)
{
    switch (status) {
    case fmi2Warning: return "logStatusWarning";
    case fmi2Discard: return "logStatusDiscard";
    case fmi2Error: return "logStatusError";
    case fmi2Fatal: return "logStatusFatal";
    default: return "logAll";
    }
}

static int category_enabled(const Instance *inst, const char *category)
{
    size_t i;
    if (!inst->logging_on) return 0;
    if (inst->n_categories == 0) return 1;
    for (i = 0; i < inst->n_categories; i++)
        if (strcmp(inst->categories[i], category) == 0 || strcmp(inst->categories[i], "logAll") == 0)
            return 1;
    return 0;
}

/* Send one literal message to a host logger ('%' doubled: the host formats it). */
static void host_log(const fmi2CallbackFunctions *host, const char *name, fmi2Status status,
                     const char *category, const char *message)
{
    size_t n = 0, i, j;
    char *escaped;
    if (host == NULL || host->logger == NULL) return;
    for (i = 0; message[i]; i++) n += message[i] == '%' ? 2 : 1;
    escaped = malloc(n + 1);
    if (escaped == NULL) return;
    for (i = 0, j = 0; message[i]; i++) {
        escaped[j++] = message[i];
        if (message[i] == '%') escaped[j++] = '%';
    }
    escaped[j] = '\0';
    host->logger(host->componentEnvironment, name ? name : "", status, category, escaped);
    free(escaped);
}

static void instance_log(Instance *inst, fmi2Status status, const char *category, const char *message)
{
    if (status > inst->worst && status != fmi2Pending) inst->worst = status;
    if (status >= fmi2Warning || category_enabled(inst, category))
        host_log(&inst->host, inst->name, status, category, message);
}

static void defer_error(Instance *inst, const char *message);

/* A message of the layer itself; returns the status the call returns for it: `status`, or for a
 * libcosim instance before its first doStep fmi2Warning for an error (see the top, item 4). */
static fmi2Status shim_logf(Instance *inst, fmi2Status status, const char *format, ...)
    __attribute__((format(printf, 3, 4)));
static fmi2Status shim_logf(Instance *inst, fmi2Status status, const char *format, ...)
{
    char message[2048];
    va_list args;
    va_start(args, format);
    vsnprintf(message, sizeof message, format, args);
    va_end(args);
    if ((status == fmi2Error || status == fmi2Discard) && inst->defer_errors && !inst->stepped) {
        defer_error(inst, message);
        return fmi2Warning;
    }
    instance_log(inst, status, status_category(status), message);
    return status;
}

/* An error logged before the first doStep of a libcosim instance: a warning now, the error of
 * the first fmi2DoStep (see the top of the file, item 4). */
static void defer_error(Instance *inst, const char *message)
{
    static const char note[] = " [reported as a warning: libcosim aborts the whole process on an "
                               "fmi2Error before the first fmi2DoStep, which returns fmi2Error]";
    size_t n = strlen(message);
    char *text = malloc(n + sizeof note);
    if (inst->deferred == NULL) inst->deferred = strdup(message);
    if (text == NULL) { instance_log(inst, fmi2Warning, "logStatusWarning", message); return; }
    memcpy(text, message, n);
    memcpy(text + n, note, sizeof note);
    instance_log(inst, fmi2Warning, "logStatusWarning", text);
    free(text);
}

static int is_libcosim(struct dl_phdr_info *info, size_t size, void *data)
{
    const char *name = info->dlpi_name, *base;
    (void)size, (void)data;
    if (name == NULL || *name == '\0') return 0;
    base = strrchr(name, '/');
    base = base ? base + 1 : name;
    return strncmp(base, "libcosim.so", 11) == 0 || strncmp(base, "libcosimc.so", 12) == 0;
}

/* 1 when errors before the first doStep are deferred: libcosim is loaded, or the variable says so. */
static int defer_initialization_errors(void)
{
    const char *setting = getenv("FLEXVEHICLE_DEFER_ERRORS");
    if (setting && *setting) return strcmp(setting, "0") != 0;
    return dl_iterate_phdr(is_libcosim, NULL) != 0;
}

/* The logger pythonfmu calls: route by instance name, give a category, note the status.
 * pythonfmu passes literal text (no format arguments), so the message is not formatted. */
static void wrapped_logger(fmi2ComponentEnvironment environment, fmi2String name, fmi2Status status,
                           fmi2String category, fmi2String message, ...)
{
    Wrapped *wrapped = environment;
    Instance *target = NULL, *inst;
    const char *cat = (category && *category) ? category : status_category(status);
    if (message == NULL) message = "";
    if (current && (name == NULL || strcmp(current->name, name) == 0)) {
        target = current;
    } else {
        pthread_mutex_lock(&lock);
        for (inst = instances; inst; inst = inst->next)
            if (name && strcmp(inst->name, name) == 0) { target = inst; break; }
        if (target == NULL && wrapped) target = wrapped->owner;
        pthread_mutex_unlock(&lock);
    }
    if (target == NULL) return;
    if ((status == fmi2Error || status == fmi2Discard) && target->defer_errors && !target->stepped
        && current == target)
        defer_error(target, message);
    else
        instance_log(target, status, cat, message);
}

/* ------------------------------------------------------------------ small helpers */
typedef struct { char *data; size_t length, capacity; } Buffer;

static void buffer_add(Buffer *b, const char *text, size_t n)
{
    if (b->length + n + 1 > b->capacity) {
        size_t capacity = (b->capacity ? b->capacity * 2 : 1024) + n;
        char *data = realloc(b->data, capacity);
        if (data == NULL) return;
        b->data = data;
        b->capacity = capacity;
    }
    memcpy(b->data + b->length, text, n);
    b->length += n;
    b->data[b->length] = '\0';
}

static void buffer_printf(Buffer *b, const char *format, ...) __attribute__((format(printf, 2, 3)));
static void buffer_printf(Buffer *b, const char *format, ...)
{
    char text[4096];
    int n;
    va_list args;
    va_start(args, format);
    n = vsnprintf(text, sizeof text, format, args);
    va_end(args);
    if (n > 0) buffer_add(b, text, (size_t)n < sizeof text ? (size_t)n : sizeof text - 1);
}

static int hex_value(char c)
{
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* fmuResourceLocation -> absolute path (malloc'd) or NULL with a reason. */
static char *resource_path(const char *location, char *why, size_t why_size)
{
    const char *p = location;
    char *path, *out;
    size_t n;
    if (location == NULL || *location == '\0') {
        snprintf(why, why_size, "fmuResourceLocation is empty");
        return NULL;
    }
    if (strncasecmp(p, "file:", 5) == 0) {          /* scheme and host are case-insensitive (RFC 3986) */
        p += 5;
        if (strncmp(p, "//", 2) == 0) {            /* an authority: empty or localhost */
            const char *host = p + 2, *slash = strchr(host, '/');
            size_t host_length = slash ? (size_t)(slash - host) : strlen(host);
            if (!(host_length == 0 || (host_length == 9 && strncasecmp(host, "localhost", 9) == 0))) {
                snprintf(why, why_size, "fmuResourceLocation '%s' names the host '%.*s'; only local "
                         "file URIs are supported", location, (int)host_length, host);
                return NULL;
            }
            p = slash ? slash : "";
        }
        path = malloc(strlen(p) + 1);
        if (path == NULL) return NULL;
        for (out = path; *p; p++) {                 /* percent-decoding */
            if (*p == '%' && hex_value(p[1]) >= 0 && hex_value(p[2]) >= 0) {
                *out++ = (char)(hex_value(p[1]) * 16 + hex_value(p[2]));
                p += 2;
            } else {
                *out++ = *p;
            }
        }
        *out = '\0';
    } else if (strstr(p, "://") != NULL) {
        snprintf(why, why_size, "fmuResourceLocation '%s' is not a file URI", location);
        return NULL;
    } else {
        path = strdup(p);                            /* a plain path */
        if (path == NULL) return NULL;
    }
    if (path[0] != '/') {
        snprintf(why, why_size, "fmuResourceLocation '%s' is not an absolute file URI", location);
        free(path);
        return NULL;
    }
    n = strlen(path);
    while (n > 1 && path[n - 1] == '/') path[--n] = '\0';
    /* pythonfmu 0.7.0 replaces "%20" by a space and cuts "file://" out of what it is given. */
    if (strstr(path, "%20") || strstr(path, "file://")) {
        snprintf(why, why_size, "resource folder '%s' contains '%%20' or 'file://', which pythonfmu "
                 "misreads; move the FMU", path);
        free(path);
        return NULL;
    }
    return path;
}

/* The directory of this library and its own path (for pythonfmu's library and NODELETE). */
static int own_path(char *path, size_t size)
{
    Dl_info info;
    if (dladdr((void *)&resource_path, &info) == 0 || info.dli_fname == NULL) return -1;
    if (realpath(info.dli_fname, path) == NULL) {
        if (strlen(info.dli_fname) >= size) return -1;
        strcpy(path, info.dli_fname);
    }
    (void)size;
    return 0;
}

/* ------------------------------------------------------------------ finding a Python */
typedef struct {
    char version[32];
    char executable[PATH_MAX], prefix[PATH_MAX], base_prefix[PATH_MAX], base_exec_prefix[PATH_MAX];
    char *libraries[8];
    int n_libraries;
    Buffer paths;     /* NUL-separated sys.path entries */
    Buffer sitedirs;  /* NUL-separated site directories */
    Buffer missing;   /* "numpy (ModuleNotFoundError: ...)", "; "-separated */
    int ok;
} Probe;

static const char PROBE_SCRIPT[] =
    "import sys, os, sysconfig, importlib\n"
    "w = sys.stdout.write\n"
    "w('version=%d.%d.%d\\n' % tuple(sys.version_info[:3]))\n"
    "for k in ('executable', 'prefix', 'base_prefix', 'base_exec_prefix'):\n"
    "    w(k + '=' + (getattr(sys, k, '') or '') + '\\n')\n"
    "for p in sys.path:\n"
    "    w('path=' + p + '\\n')\n"
    "try:\n"
    "    import site\n"
    "    dirs = list(site.getsitepackages())\n"
    "    if site.ENABLE_USER_SITE: dirs.append(site.getusersitepackages())\n"
    "    for d in dirs: w('sitedir=' + d + '\\n')\n"
    "except Exception: pass\n"
    "libs = []\n"
    "try:\n"
    "    for line in open('/proc/self/maps'):\n"
    "        f = line.split(None, 5)\n"
    "        if len(f) == 6 and '/libpython' in f[5] and f[5].strip() not in libs: libs.append(f[5].strip())\n"
    "except Exception: pass\n"
    "v = sysconfig.get_config_var\n"
    "mm = '%d.%d' % tuple(sys.version_info[:2])\n"
    "dirs = [v('LIBDIR') or '', os.path.join(v('LIBDIR') or '', v('MULTIARCH') or ''), v('LIBPL') or '',"
    " os.path.join(sys.base_prefix, 'lib')]\n"
    "names = [v('INSTSONAME') or '', v('LDLIBRARY') or '', 'libpython%s.so.1.0' % mm, 'libpython%s.so' % mm,"
    " 'libpython3.so']\n"
    "for d in dirs:\n"
    "    for n in names:\n"
    "        p = os.path.join(d, n)\n"
    "        if d and '.so' in n and os.path.isfile(p) and os.path.realpath(p) not in [os.path.realpath(x) for x in libs]:\n"
    "            libs.append(p)\n"
    "for l in libs: w('libpython=' + l + '\\n')\n"
    "for m in sys.argv[1:]:\n"
    "    try: importlib.import_module(m)\n"
    "    except BaseException as e: w('missing=%s (%s: %s)\\n' % (m, type(e).__name__, str(e).replace('\\n', ' ')))\n"
    "w('ok=1\\n')\n";

extern char **environ;

/* Run `python -c PROBE_SCRIPT modules...`; fills `probe`; returns 0, or -1 with a reason. */
static int run_probe(const char *python, Probe *probe, char *why, size_t why_size)
{
    char *argv[24];
    char modules[512];
    char *token, *save = NULL;
    int argc = 0, pipe_fds[2], status = 0, spawned;
    pid_t pid;
    posix_spawn_file_actions_t actions;
    char **env;
    size_t n_env = 0, i, k = 0;
    Buffer output = {0};
    time_t deadline = time(NULL) + 120;
    char *line, *end;

    memset(probe, 0, sizeof *probe);
    if (python[0] != '/') {
        snprintf(why, why_size, "is not an absolute path (%s must name the interpreter by its full "
                 "path, e.g. /usr/bin/python3)", SHIM_PYTHON_VARIABLE);
        return -1;
    }
    argv[argc++] = (char *)python;
    argv[argc++] = "-I";          /* isolated: no PYTHON* variables, no user site, no working folder */
    argv[argc++] = "-X";
    argv[argc++] = "utf8";
    argv[argc++] = "-c";
    argv[argc++] = (char *)PROBE_SCRIPT;
    snprintf(modules, sizeof modules, "%s", SHIM_REQUIRED_MODULES);
    for (token = strtok_r(modules, " ", &save); token && argc < 22; token = strtok_r(NULL, " ", &save))
        argv[argc++] = token;
    argv[argc] = NULL;

    /* The host's environment without the variables that redirect an interpreter elsewhere. */
    while (environ && environ[n_env]) n_env++;
    env = calloc(n_env + 1, sizeof *env);
    if (env == NULL) return -1;
    for (i = 0; i < n_env; i++)
        if (strncmp(environ[i], "PYTHONHOME=", 11) != 0 && strncmp(environ[i], "PYTHONEXECUTABLE=", 17) != 0
            && strncmp(environ[i], "LD_PRELOAD=", 11) != 0)
            env[k++] = environ[i];
    env[k] = NULL;

    if (pipe(pipe_fds) != 0) { free(env); snprintf(why, why_size, "pipe failed"); return -1; }
    fcntl(pipe_fds[0], F_SETFD, FD_CLOEXEC);
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_adddup2(&actions, pipe_fds[1], 1);
    posix_spawn_file_actions_addopen(&actions, 2, "/dev/null", O_WRONLY, 0);
    posix_spawn_file_actions_addclose(&actions, pipe_fds[1]);
    spawned = posix_spawn(&pid, python, &actions, NULL, argv, env);
    if (spawned != 0) {
        posix_spawn_file_actions_destroy(&actions);
        close(pipe_fds[0]); close(pipe_fds[1]); free(env);
        snprintf(why, why_size, "cannot be run (%s)", strerror(spawned));
        return -1;
    }
    posix_spawn_file_actions_destroy(&actions);
    free(env);
    close(pipe_fds[1]);
    for (;;) {
        char chunk[4096];
        struct pollfd fd = {pipe_fds[0], POLLIN, 0};
        ssize_t got;
        int ready = poll(&fd, 1, 1000);
        if (ready < 0 && errno == EINTR) continue;
        if (ready == 0) {
            if (time(NULL) > deadline) { kill(pid, SIGKILL); break; }
            continue;
        }
        got = read(pipe_fds[0], chunk, sizeof chunk);
        if (got < 0 && errno == EINTR) continue;
        if (got <= 0) break;
        buffer_add(&output, chunk, (size_t)got);
    }
    close(pipe_fds[0]);
    while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {}

    for (line = output.data; line && *line; line = end) {
        char *value;
        end = strchr(line, '\n');
        if (end) *end++ = '\0'; else end = line + strlen(line);
        value = strchr(line, '=');
        if (value == NULL) continue;
        *value++ = '\0';
        if (strcmp(line, "version") == 0) snprintf(probe->version, sizeof probe->version, "%s", value);
        else if (strcmp(line, "executable") == 0) snprintf(probe->executable, PATH_MAX, "%s", value);
        else if (strcmp(line, "prefix") == 0) snprintf(probe->prefix, PATH_MAX, "%s", value);
        else if (strcmp(line, "base_prefix") == 0) snprintf(probe->base_prefix, PATH_MAX, "%s", value);
        else if (strcmp(line, "base_exec_prefix") == 0) snprintf(probe->base_exec_prefix, PATH_MAX, "%s", value);
        else if (strcmp(line, "path") == 0) buffer_add(&probe->paths, value, strlen(value) + 1);
        else if (strcmp(line, "sitedir") == 0) buffer_add(&probe->sitedirs, value, strlen(value) + 1);
        else if (strcmp(line, "libpython") == 0 && probe->n_libraries < 8) probe->libraries[probe->n_libraries++] = strdup(value);
        else if (strcmp(line, "missing") == 0) {
            if (probe->missing.length) buffer_add(&probe->missing, "; ", 2);
            buffer_add(&probe->missing, value, strlen(value));
        } else if (strcmp(line, "ok") == 0) probe->ok = 1;
    }
    free(output.data);
    if (!probe->ok) {
        if (WIFEXITED(status) && WEXITSTATUS(status) == 127)
            snprintf(why, why_size, "cannot be run");
        else
            snprintf(why, why_size, "does not answer as a CPython 3 (exit status %d)",
                     WIFEXITED(status) ? WEXITSTATUS(status) : -1);
        return -1;
    }
    if (probe->version[0] != '3') {
        snprintf(why, why_size, "is Python %s; a CPython 3 is needed", probe->version);
        return -1;
    }
    if (probe->missing.length) {
        snprintf(why, why_size, "is Python %s without the packages the FMU needs: %s", probe->version,
                 probe->missing.data);
        return -1;
    }
    if (probe->n_libraries == 0) {
        snprintf(why, why_size, "is Python %s without a shared libpython (built without "
                 "--enable-shared)", probe->version);
        return -1;
    }
    return 0;
}

static void probe_free(Probe *probe)
{
    int i;
    for (i = 0; i < probe->n_libraries; i++) free(probe->libraries[i]);
    free(probe->paths.data);
    free(probe->sitedirs.data);
    free(probe->missing.data);
    memset(probe, 0, sizeof *probe);
}

/* python3 on PATH, or "" */
static void python_on_path(char *out, size_t size)
{
    const char *path = getenv("PATH");
    char *copy, *dir, *save = NULL;
    out[0] = '\0';
    if (path == NULL) return;
    copy = strdup(path);
    if (copy == NULL) return;
    for (dir = strtok_r(copy, ":", &save); dir; dir = strtok_r(NULL, ":", &save)) {
        char candidate[PATH_MAX];
        snprintf(candidate, sizeof candidate, "%s/python3", *dir ? dir : ".");
        if (access(candidate, X_OK) == 0) { snprintf(out, size, "%s", candidate); break; }
    }
    free(copy);
}

/* A Python bytes literal of `text` (every byte \x-escaped), decoded as a file system path. */
static void add_path_literal(Buffer *b, const char *text)
{
    const unsigned char *p;
    buffer_add(b, "os.fsdecode(b'", 14);
    for (p = (const unsigned char *)text; *p; p++) buffer_printf(b, "\\x%02x", *p);
    buffer_add(b, "')", 2);
}

static void *symbol(void *library, const char *name)
{
    void *found = dlsym(library, name);
    return found ? found : dlsym(RTLD_DEFAULT, name);
}

/* 1 when the host's environment gives an ASCII locale (C, POSIX, LANG unset): Python then starts
 * in UTF-8 mode, else a non-ASCII path of the FMU is a UnicodeEncodeError. */
static int ascii_locale(void)
{
    locale_t environment = newlocale(LC_CTYPE_MASK, "", (locale_t)0);
    const char *codeset;
    int ascii;
    if (environment == (locale_t)0) return 1;
    codeset = nl_langinfo_l(CODESET, environment);
    ascii = codeset == NULL || strcmp(codeset, "ANSI_X3.4-1968") == 0 || strcmp(codeset, "ASCII") == 0;
    freelocale(environment);
    return ascii;
}

/* Python >= 3.14 (PEP 741): initialize by configuration names, no struct layouts. 0 if done. */
static int init_config_api(void *library, const char *program, const char *home)
{
    typedef struct PyInitConfig PyInitConfig;
    PyInitConfig *(*create)(void) = (PyInitConfig * (*)(void)) dlsym(library, "PyInitConfig_Create");
    void (*release)(PyInitConfig *) = (void (*)(PyInitConfig *))dlsym(library, "PyInitConfig_Free");
    int (*set_int)(PyInitConfig *, const char *, long long) =
        (int (*)(PyInitConfig *, const char *, long long))dlsym(library, "PyInitConfig_SetInt");
    int (*set_str)(PyInitConfig *, const char *, const char *) =
        (int (*)(PyInitConfig *, const char *, const char *))dlsym(library, "PyInitConfig_SetStr");
    int (*initialize)(PyInitConfig *) = (int (*)(PyInitConfig *))dlsym(library, "Py_InitializeFromInitConfig");
    PyInitConfig *config;
    int failed;
    if (!create || !release || !set_int || !set_str || !initialize) return -1;
    config = create();
    if (config == NULL) return -1;
    if (ascii_locale()) (void)set_int(config, "utf8_mode", 1);
    failed = set_str(config, "program_name", program) || set_str(config, "home", home)
             || set_int(config, "use_environment", 0) || set_int(config, "install_signal_handlers", 0)
             || initialize(config);
    release(config);
    return failed ? -1 : 0;
}

/* Load and initialize the interpreter of `probe`; 0 or -1 with a reason. */
static int start_python(Probe *probe, char *why, size_t why_size)
{
    void *library = NULL;
    int i;
    wchar_t *program, *home;
    char home_text[2 * PATH_MAX + 2];
    Buffer script = {0};
    const char *p;

    for (i = 0; i < probe->n_libraries && library == NULL; i++)
        library = dlopen(probe->libraries[i], RTLD_NOW | RTLD_GLOBAL | RTLD_NODELETE);
    if (library == NULL) {
        snprintf(why, why_size, "its libpython %s cannot be loaded: %s", probe->libraries[0], dlerror());
        return -1;
    }
    py.Py_IsInitialized = (py_int_void)symbol(library, "Py_IsInitialized");
    py.Py_InitializeEx = (void (*)(int))symbol(library, "Py_InitializeEx");
    py.Py_SetProgramName = (void (*)(const wchar_t *))symbol(library, "Py_SetProgramName");
    py.Py_SetPythonHome = (void (*)(const wchar_t *))symbol(library, "Py_SetPythonHome");
    py.Py_DecodeLocale = (wchar_t * (*)(const char *, size_t *)) symbol(library, "Py_DecodeLocale");
    py.PyRun_SimpleString = (int (*)(const char *))symbol(library, "PyRun_SimpleString");
    py.PyEval_SaveThread = (void *(*)(void))symbol(library, "PyEval_SaveThread");
    py.PyGILState_Ensure = (int (*)(void))symbol(library, "PyGILState_Ensure");
    py.PyGILState_Release = (void (*)(int))symbol(library, "PyGILState_Release");
    py.Py_IgnoreEnvironmentFlag = (int *)symbol(library, "Py_IgnoreEnvironmentFlag");
    if (!py.Py_IsInitialized || !py.PyRun_SimpleString || !py.PyEval_SaveThread) {
        snprintf(why, why_size, "its libpython lacks the embedding API");
        return -1;
    }
    if (py.Py_IsInitialized()) return 0;   /* another FMU's layer was faster */

    snprintf(home_text, sizeof home_text, "%s%s%s", probe->base_prefix,
             strcmp(probe->base_prefix, probe->base_exec_prefix) && probe->base_exec_prefix[0] ? ":" : "",
             strcmp(probe->base_prefix, probe->base_exec_prefix) ? probe->base_exec_prefix : "");
    if (init_config_api(library, probe->executable, home_text) != 0) {
        /* Python < 3.14: the legacy calls (deprecated since 3.11, present up to 3.15) */
        if (!py.Py_InitializeEx || !py.Py_DecodeLocale) {
            snprintf(why, why_size, "its libpython has neither PyInitConfig nor Py_InitializeEx");
            return -1;
        }
        if (ascii_locale()) {
            int *utf8_mode = (int *)symbol(library, "Py_UTF8Mode");
            if (utf8_mode) *utf8_mode = 1;    /* before Py_DecodeLocale, which honours it */
        }
        program = py.Py_DecodeLocale(probe->executable, NULL);
        home = py.Py_DecodeLocale(home_text, NULL);
        if (py.Py_IgnoreEnvironmentFlag) *py.Py_IgnoreEnvironmentFlag = 1;
        if (py.Py_SetProgramName && program) py.Py_SetProgramName(program);  /* Python keeps the pointer */
        if (py.Py_SetPythonHome && home) py.Py_SetPythonHome(home);
        py.Py_InitializeEx(0);             /* 0: leave the host's signal handlers alone */
    }
    if (!py.Py_IsInitialized()) {
        snprintf(why, why_size, "Py_InitializeEx failed");
        return -1;
    }
    /* The interpreter's own sys.path and prefixes, and its site directories' .pth files. */
    buffer_printf(&script, "import os, sys, site\nsys.prefix = sys.exec_prefix = ");
    add_path_literal(&script, probe->prefix);
    buffer_printf(&script, "\nwanted = [");
    for (p = probe->paths.data; p && p < probe->paths.data + probe->paths.length; p += strlen(p) + 1) {
        add_path_literal(&script, p);
        buffer_add(&script, ", ", 2);
    }
    buffer_printf(&script, "]\nsys.path[:] = wanted\nfor d in [");
    for (p = probe->sitedirs.data; p && p < probe->sitedirs.data + probe->sitedirs.length; p += strlen(p) + 1) {
        add_path_literal(&script, p);
        buffer_add(&script, ", ", 2);
    }
    buffer_printf(&script, "]:\n    if os.path.isdir(d): site.addsitedir(d)\n"
                           "sys.path[:] = wanted + [x for x in sys.path if x not in wanted]\n");
    if (script.data == NULL || py.PyRun_SimpleString(script.data) != 0) {
        free(script.data);
        py.PyEval_SaveThread();
        snprintf(why, why_size, "setting up sys.path failed");
        return -1;
    }
    free(script.data);
    py.PyEval_SaveThread();                /* release the GIL: pythonfmu takes it per call */
    started_python = 1;
    return 0;
}

/* Make sure an interpreter runs in this process; 0, or -1 with the whole story in `report`. */
static int ensure_python(Buffer *report, char *chosen, size_t chosen_size)
{
    py_int_void is_initialized = (py_int_void)dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    const char *variable = getenv(SHIM_PYTHON_VARIABLE);
    char on_path[PATH_MAX] = "";
    const char *candidates[3], *labels[3];
    int n = 0, i;

    if (is_initialized && is_initialized()) {          /* a Python host, or another FMU did it */
        snprintf(chosen, chosen_size, "the interpreter already running in this process");
        return 0;
    }
    if (variable && *variable) {
        candidates[n] = variable; labels[n++] = SHIM_PYTHON_VARIABLE;
    } else {
        if (SHIM_BUILD_PYTHON[0]) { candidates[n] = SHIM_BUILD_PYTHON; labels[n++] = "recorded at build time"; }
        python_on_path(on_path, sizeof on_path);
        if (on_path[0]) { candidates[n] = on_path; labels[n++] = "python3 on PATH"; }
    }
    buffer_printf(report, "no suitable Python found (the FMU needs a CPython 3 with %s):", SHIM_REQUIRED_MODULES);
    if (!(variable && *variable))
        buffer_printf(report, " %s is not set;", SHIM_PYTHON_VARIABLE);
    for (i = 0; i < n; i++) {
        Probe probe;
        char why[1536] = "";
        if (run_probe(candidates[i], &probe, why, sizeof why) == 0 && start_python(&probe, why, sizeof why) == 0) {
            snprintf(chosen, chosen_size, "Python %s at %s (%s)", probe.version, candidates[i], labels[i]);
            probe_free(&probe);
            return 0;
        }
        probe_free(&probe);
        buffer_printf(report, " %s (%s) %s;", candidates[i], labels[i], why);
        if (py.Py_IsInitialized && py.Py_IsInitialized()) break;   /* half started: no other */
    }
    if (n == 0 || !(variable && *variable)) {
        if (!on_path[0] && !(variable && *variable)) buffer_printf(report, " no python3 on PATH;");
    }
    buffer_printf(report, " set %s to a python3 that has %s (flexvehicle README, FMI tools)",
                  SHIM_PYTHON_VARIABLE, SHIM_REQUIRED_MODULES);
    return -1;
}

/* ------------------------------------------------------------------ exit handling */
static void release_interpreter_holder(void)
{
    if (inner.finalizePythonInterpreter) inner.finalizePythonInterpreter();
}

static void at_exit(void)
{
    /* Runs before the C++ static destructors registered earlier (pythonfmu's holder among
     * them): empty the holder now so that neither its destructor nor pythonfmu's library
     * destructor frees it again. Live instances keep their own references. */
    pthread_mutex_lock(&lock);
    release_interpreter_holder();
    pthread_mutex_unlock(&lock);
}

/* The value of the first attribute `attribute` in the first 1 MiB of the modelDescription.xml next
 * to the resources folder; 0, or -1 when there is none. */
static int model_attribute(const char *resources, const char *attribute, char *out, size_t size)
{
    char path[PATH_MAX], pattern[64], *text, *p;
    FILE *file;
    size_t got, n = strlen(attribute);
    int found = -1;
    snprintf(path, sizeof path, "%s/../modelDescription.xml", resources);
    file = fopen(path, "rb");
    if (file == NULL) return -1;
    text = malloc((1 << 20) + 1);
    if (text == NULL) { fclose(file); return -1; }
    got = fread(text, 1, 1 << 20, file);
    fclose(file);
    text[got] = '\0';
    snprintf(pattern, sizeof pattern, "%s=\"", attribute);
    for (p = strstr(text, pattern); p; p = strstr(p + 1, pattern)) {
        if (p > text && (p[-1] == ' ' || p[-1] == '\t' || p[-1] == '\n' || p[-1] == '\r')) {
            char *end = strchr(p + n + 2, '"');
            if (end && (size_t)(end - (p + n + 2)) < size) {
                snprintf(out, size, "%.*s", (int)(end - (p + n + 2)), p + n + 2);
                found = 0;
            }
            break;
        }
    }
    free(text);
    return found;
}

/* pythonfmu's library, from the resources folder of the instance (checked by fmi2Instantiate):
 * resources/linux64/<modelIdentifier>.pythonfmu, the identifier read from modelDescription.xml
 * (a host may copy or rename binaries/linux64/<id>.so), else this library's file name. */
static int load_inner(const char *resources, char *why, size_t why_size)
{
    char path[PATH_MAX], self[PATH_MAX], identifier[256];
    const char *name;
    void *library;
    size_t n;
    if (inner_loaded) return 0;
    if (own_path(self, sizeof self) != 0) { snprintf(why, why_size, "cannot find this library's path"); return -1; }
    if (model_attribute(resources, "modelIdentifier", identifier, sizeof identifier) == 0 && identifier[0]
        && strchr(identifier, '/') == NULL) {
        name = identifier;
        n = strlen(name);
    } else {
        name = strrchr(self, '/');
        name = name ? name + 1 : self;
        n = strlen(name);
        if (n > 3 && strcmp(name + n - 3, ".so") == 0) n -= 3;
    }
    snprintf(path, sizeof path, "%s/" SHIM_INNER_DIRECTORY "/%.*s" SHIM_INNER_SUFFIX, resources, (int)n, name);
    library = dlopen(path, RTLD_NOW | RTLD_LOCAL | RTLD_NODELETE);
    if (library == NULL) { snprintf(why, why_size, "cannot load pythonfmu's library: %s", dlerror()); return -1; }
#define LOAD_POINTER(ret, name, args) \
    inner.name = (ret(*) args)dlsym(library, #name); \
    if (inner.name == NULL) { snprintf(why, why_size, "%s lacks %s", path, #name); return -1; }
    INNER_FUNCTIONS(LOAD_POINTER)
#undef LOAD_POINTER
    inner.finalizePythonInterpreter = (void (*)(void))dlsym(library, "finalizePythonInterpreter");
    /* This library stays too: a host's dlclose must not unmap the callbacks pythonfmu holds. */
    dlopen(self, RTLD_NOW | RTLD_NOLOAD | RTLD_NODELETE);
    inner_loaded = 1;
    return 0;
}

/* ------------------------------------------------------------------ calls */
static Instance *begin(fmi2Component c)
{
    Instance *inst = c;
    inst->worst = fmi2OK;
    current = inst;
    return inst;
}

/* The status of a forwarded call: pythonfmu's, raised by what the slave logged during it. */
static fmi2Status finish(Instance *inst, fmi2Status status, int is_step)
{
    fmi2Status worst = inst->worst;
    current = NULL;
    if (status == fmi2Fatal) { inst->fatal = 1; return fmi2Fatal; }
    if (worst >= fmi2Error && status < fmi2Error) status = fmi2Error;
    else if (worst == fmi2Discard && status < fmi2Discard) status = is_step ? fmi2Discard : fmi2Warning;
    else if (worst == fmi2Warning && status == fmi2OK) status = fmi2Warning;
    return status;
}

#define CHECK(c, call) do { \
    if ((c) == NULL) return fmi2Error; \
    if (((Instance *)(c))->fatal) { \
        shim_logf((Instance *)(c), fmi2Fatal, "%s refused: an earlier call ended with fmi2Fatal; only " \
                  "fmi2FreeInstance is possible", call); \
        return fmi2Fatal; \
    } } while (0)

/* pythonfmu 0.7.0 puts the resources folder on sys.path at every fmi2Instantiate and never takes
 * it off (7 -> 37 entries after 30 instances): take one entry off when the instance goes. */
static void forget_path(const char *resources)
{
    int (*ensure)(void) = (int (*)(void))dlsym(RTLD_DEFAULT, "PyGILState_Ensure");
    void (*release)(int) = (void (*)(int))dlsym(RTLD_DEFAULT, "PyGILState_Release");
    int (*run)(const char *) = (int (*)(const char *))dlsym(RTLD_DEFAULT, "PyRun_SimpleString");
    py_int_void is_initialized = (py_int_void)dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    Buffer script = {0};
    int gil;
    if (resources == NULL || !ensure || !release || !run || !is_initialized || !is_initialized()) return;
    buffer_printf(&script, "import os, sys as _s\n_p = ");
    add_path_literal(&script, resources);
    buffer_printf(&script, "\nfor _i in range(len(_s.path) - 1, -1, -1):\n"
                           "    if _s.path[_i] in (_p, _p + '/'):\n        del _s.path[_i]\n        break\n"
                           "del _s, _p, _i\n");
    if (script.data) {
        gil = ensure();
        run(script.data);
        release(gil);
    }
    free(script.data);
}

/* The FMU states an instance handed out: only these may be set, serialized or freed. */
static long state_index(const Instance *inst, fmi2FMUstate state)
{
    size_t i;
    for (i = 0; i < inst->n_states; i++) if (inst->states[i] == state) return (long)i;
    return -1;
}

static int remember_state(Instance *inst, fmi2FMUstate state, double time)
{
    if (inst->n_states == inst->capacity_states) {
        size_t capacity = inst->capacity_states ? 2 * inst->capacity_states : 8;
        fmi2FMUstate *states = realloc(inst->states, capacity * sizeof *states);
        double *times;
        if (states == NULL) return -1;
        inst->states = states;
        times = realloc(inst->state_times, capacity * sizeof *times);
        if (times == NULL) return -1;
        inst->state_times = times;
        inst->capacity_states = capacity;
    }
    inst->states[inst->n_states] = state;
    inst->state_times[inst->n_states++] = time;
    return 0;
}

static void forget_state(Instance *inst, long index)
{
    inst->states[index] = inst->states[inst->n_states - 1];
    inst->state_times[index] = inst->state_times[inst->n_states - 1];
    inst->n_states--;
}

static int valid_utf8(const unsigned char *p)
{
    while (*p) {
        int n = *p < 0x80 ? 0 : (*p & 0xE0) == 0xC0 ? 1 : (*p & 0xF0) == 0xE0 ? 2 : (*p & 0xF8) == 0xF0 ? 3 : -1;
        if (n < 0 || (n == 1 && *p < 0xC2)) return 0;
        p++;
        while (n-- > 0) { if ((*p & 0xC0) != 0x80) return 0; p++; }
    }
    return 1;
}

static const char *phase_name(int phase)
{
    switch (phase) {
    case PHASE_INSTANTIATED: return "instantiated (before fmi2EnterInitializationMode)";
    case PHASE_INITIALIZATION: return "in initialization mode";
    case PHASE_INITIALIZED: return "initialized";
    default: return "terminated";
    }
}

/* fmi2Error with a message unless the instance is in one of the phases of `allowed` (a bit set). */
#define IN_PHASE(c, call, allowed) do { \
    if (!(((allowed) >> ((Instance *)(c))->phase) & 1)) { \
        return shim_logf((Instance *)(c), fmi2Error, "%s refused: the instance is %s (FMI 2.0 co-simulation " \
                         "state machine)", call, phase_name(((Instance *)(c))->phase)); \
    } } while (0)
#define BIT(phase) (1 << (phase))

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                     fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                                     fmi2Boolean visible, fmi2Boolean loggingOn)
{
    char why[2048], chosen[PATH_MAX + 128] = "";
    char *resources = NULL;
    Buffer report = {0};
    Instance *inst;
    Wrapped *wrapped;
    fmi2Component component;
    char check[PATH_MAX + 32];
    const char *name = instanceName ? instanceName : "";
    int started_before, started_now;

    if (functions == NULL) return NULL;
    if (fmuType != fmi2CoSimulation) {
        host_log(functions, name, fmi2Error, "logStatusError", "this FMU supports co-simulation only (fmuType must be fmi2CoSimulation)");
        return NULL;
    }
    resources = resource_path(fmuResourceLocation, why, sizeof why);
    if (resources == NULL) { host_log(functions, name, fmi2Error, "logStatusError", why); return NULL; }
    snprintf(check, sizeof check, "%s/slavemodule.txt", resources);
    if (access(check, R_OK) != 0) {
        snprintf(why, sizeof why, "fmuResourceLocation '%s' is not this FMU's resources folder (%s is missing)",
                 fmuResourceLocation, check);
        host_log(functions, name, fmi2Error, "logStatusError", why);
        free(resources);
        return NULL;
    }
    {   /* the GUID: this FMU's (the host read it from the same modelDescription.xml) */
        char guid[256];
        if (model_attribute(resources, "guid", guid, sizeof guid) == 0
            && strcmp(guid, fmuGUID ? fmuGUID : "") != 0) {
            snprintf(why, sizeof why, "fmuGUID '%.200s' is not the GUID '%s' of the FMU at fmuResourceLocation "
                     "(its modelDescription.xml): another FMU's resources, or a stale GUID", fmuGUID ? fmuGUID : "",
                     guid);
            host_log(functions, name, fmi2Error, "logStatusError", why);
            free(resources);
            return NULL;
        }
    }

    pthread_mutex_lock(&lock);
    started_before = started_python;
    if (ensure_python(&report, chosen, sizeof chosen) != 0) {
        pthread_mutex_unlock(&lock);
        host_log(functions, name, fmi2Error, "logStatusError", report.data ? report.data : "no Python");
        free(report.data);
        free(resources);
        return NULL;
    }
    free(report.data);
    if (load_inner(resources, why, sizeof why) != 0) {
        pthread_mutex_unlock(&lock);
        host_log(functions, name, fmi2Error, "logStatusError", why);
        free(resources);
        return NULL;
    }
    started_now = started_python && !started_before;
    pthread_mutex_unlock(&lock);

    inst = calloc(1, sizeof *inst);
    wrapped = calloc(1, sizeof *wrapped);
    if (inst == NULL || wrapped == NULL || (inst->name = strdup(name)) == NULL) {
        free(inst); free(wrapped); free(resources);
        return NULL;
    }
    inst->host = *functions;
    inst->logging_on = loggingOn != fmi2False;
    inst->phase = PHASE_INSTANTIATED;
    inst->next_time = NAN;
    inst->resources = strdup(resources);
    inst->defer_errors = defer_initialization_errors();
    wrapped->callbacks = *functions;
    wrapped->callbacks.logger = wrapped_logger;
    wrapped->callbacks.componentEnvironment = wrapped;
    wrapped->owner = inst;
    inst->wrapped = wrapped;
    if (started_now && inst->logging_on)
        shim_logf(inst, fmi2OK, "started %s", chosen);

    pthread_mutex_lock(&lock);
    inst->next = instances;
    instances = inst;
    pthread_mutex_unlock(&lock);

    begin(inst);
    /* pythonfmu always logs (the layer filters): errors must be seen to be returned. */
    component = inner.fmi2Instantiate(name, fmuType, fmuGUID, resources, &wrapped->callbacks, visible, fmi2True);
    current = NULL;
    free(resources);
    resources = NULL;
    pthread_mutex_lock(&lock);
    if (component == NULL) {
        Instance **link;
        for (link = &instances; *link; link = &(*link)->next)
            if (*link == inst) { *link = inst->next; break; }
        wrapped->owner = NULL;
        pthread_mutex_unlock(&lock);
        free(inst->resources);
        free(inst->name);
        free(inst);
        return NULL;
    }
    inst->component = component;
    n_instances++;
    if (!exit_handler_registered) {      /* after pythonfmu registered its static destructors */
        exit_handler_registered = 1;
        atexit(at_exit);
    }
    pthread_mutex_unlock(&lock);
    return inst;
}

EXPORT void fmi2FreeInstance(fmi2Component c)
{
    Instance *inst = c, **link;
    size_t i;
    if (inst == NULL) return;
    if (!inst->fatal) {        /* after fmi2Fatal pythonfmu's instance is broken: leak it */
        begin(inst);
        for (i = 0; i < inst->n_states; i++) inner.fmi2FreeFMUstate(inst->component, &inst->states[i]);
        inner.fmi2FreeInstance(inst->component);
        current = NULL;
        forget_path(inst->resources);
    }
    pthread_mutex_lock(&lock);
    for (link = &instances; *link; link = &(*link)->next)
        if (*link == inst) { *link = inst->next; break; }
    inst->wrapped->owner = NULL;
    if (--n_instances == 0) release_interpreter_holder();
    pthread_mutex_unlock(&lock);
    for (i = 0; i < inst->n_categories; i++) free(inst->categories[i]);
    free(inst->categories);
    free(inst->states);
    free(inst->state_times);
    free(inst->resources);
    free(inst->deferred);
    free(inst->name);
    free(inst);
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                                      const fmi2String categories[])
{
    Instance *inst = c;
    size_t i;
    CHECK(c, "fmi2SetDebugLogging");
    for (i = 0; i < inst->n_categories; i++) free(inst->categories[i]);
    free(inst->categories);
    inst->categories = NULL;
    inst->n_categories = 0;
    inst->logging_on = loggingOn != fmi2False;
    if (nCategories > 0 && categories != NULL) {
        inst->categories = calloc(nCategories, sizeof *inst->categories);
        if (inst->categories == NULL) return fmi2Error;
        for (i = 0; i < nCategories; i++)
            if (categories[i]) inst->categories[inst->n_categories++] = strdup(categories[i]);
    }
    return fmi2OK;
}

#define FORWARD(call, is_step, ...) do { \
    fmi2Status status_; \
    CHECK(c, #call); \
    begin(c); \
    status_ = inner.call(((Instance *)c)->component, ##__VA_ARGS__); \
    return finish((Instance *)c, status_, is_step); \
} while (0)

/* A forwarded call whose status decides the next phase. */
#define FORWARD_STATUS(status, call, ...) do { \
    begin(c); \
    status = finish((Instance *)c, inner.call(((Instance *)c)->component, ##__VA_ARGS__), 0); \
} while (0)

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                                      fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    fmi2Status status;
    CHECK(c, "fmi2SetupExperiment");
    IN_PHASE(c, "fmi2SetupExperiment", BIT(PHASE_INSTANTIATED));
    FORWARD_STATUS(status, fmi2SetupExperiment, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime);
    if (status <= fmi2Warning) ((Instance *)c)->start_time = startTime;
    return status;
}
EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    fmi2Status status;
    CHECK(c, "fmi2EnterInitializationMode");
    IN_PHASE(c, "fmi2EnterInitializationMode", BIT(PHASE_INSTANTIATED));
    FORWARD_STATUS(status, fmi2EnterInitializationMode);
    /* after fmi2Error too: the slave then reports its problem at every later call */
    if (status <= fmi2Error) ((Instance *)c)->phase = PHASE_INITIALIZATION;
    return status;
}
EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    fmi2Status status;
    CHECK(c, "fmi2ExitInitializationMode");
    IN_PHASE(c, "fmi2ExitInitializationMode", BIT(PHASE_INITIALIZATION));
    FORWARD_STATUS(status, fmi2ExitInitializationMode);
    if (status <= fmi2Error) {   /* an invalid parameter: every doStep is fmi2Error with its message */
        ((Instance *)c)->phase = PHASE_INITIALIZED;
        ((Instance *)c)->next_time = ((Instance *)c)->start_time;
    }
    return status;
}
EXPORT fmi2Status fmi2Terminate(fmi2Component c)
{
    fmi2Status status;
    CHECK(c, "fmi2Terminate");
    IN_PHASE(c, "fmi2Terminate", BIT(PHASE_INITIALIZED));
    FORWARD_STATUS(status, fmi2Terminate);
    if (status <= fmi2Warning) ((Instance *)c)->phase = PHASE_TERMINATED;
    return status;
}
EXPORT fmi2Status fmi2Reset(fmi2Component c)
{
    fmi2Status status;
    CHECK(c, "fmi2Reset");
    FORWARD_STATUS(status, fmi2Reset);
    if (status <= fmi2Warning) {
        ((Instance *)c)->phase = PHASE_INSTANTIATED;
        ((Instance *)c)->start_time = 0.0;
        ((Instance *)c)->next_time = NAN;
        ((Instance *)c)->stepped = 0;
        free(((Instance *)c)->deferred);
        ((Instance *)c)->deferred = NULL;
    }
    return status;
}
EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{ FORWARD(fmi2GetReal, 0, vr, nvr, value); }
EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{ FORWARD(fmi2GetInteger, 0, vr, nvr, value); }
EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{ FORWARD(fmi2GetBoolean, 0, vr, nvr, value); }
EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{ FORWARD(fmi2GetString, 0, vr, nvr, value); }
EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{ FORWARD(fmi2SetReal, 0, vr, nvr, value); }
EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{ FORWARD(fmi2SetInteger, 0, vr, nvr, value); }
EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{ FORWARD(fmi2SetBoolean, 0, vr, nvr, value); }
EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    size_t i;
    CHECK(c, "fmi2SetString");
    if (nvr > 0 && (vr == NULL || value == NULL)) {
        return shim_logf(c, fmi2Error, "fmi2SetString refused: NULL value reference or value array");
    }
    for (i = 0; i < nvr; i++)   /* pythonfmu decodes UTF-8: anything else was fmi2Fatal */
        if (value[i] != NULL && !valid_utf8((const unsigned char *)value[i])) {
            return shim_logf(c, fmi2Error, "fmi2SetString refused: the value of value reference %u is not UTF-8 text",
                      vr[i]);
        }
    FORWARD(fmi2SetString, 0, vr, nvr, value);
}

static double magnitude(double x) { return x < 0.0 ? -x : x; }   /* no libm: build.py links none */

/* The time of the instance now, for the state it is about to hand out (NAN when unknown). */
static double instance_time(const Instance *inst)
{
    return inst->phase == PHASE_INITIALIZED ? inst->next_time : NAN;
}

/* The end of a get or deserialize: `fresh` (pythonfmu's new state, `status` its call's) goes to the
 * host in *state. The state *state held, when it is one of this instance's, is freed: updating an
 * existing state leaked it (an unknown pointer, not NULL, is taken as a new state, as before). */
static fmi2Status hand_out_state(Instance *inst, fmi2Status status, fmi2FMUstate fresh, fmi2FMUstate *state,
                                 double time)
{
    fmi2FMUstate old = *state;
    long index = old ? state_index(inst, old) : -1;
    if (status > fmi2Warning || fresh == NULL) return status > fmi2Warning ? status : fmi2Error;
    if (index >= 0) {
        begin(inst);
        inner.fmi2FreeFMUstate(inst->component, &old);
        current = NULL;
        forget_state(inst, index);
    }
    if (remember_state(inst, fresh, time) != 0) return fmi2Error;
    *state = fresh;
    return status;
}

EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    Instance *inst = c;
    fmi2FMUstate fresh = NULL;
    fmi2Status status;
    CHECK(c, "fmi2GetFMUstate");
    if (state == NULL) {
        return shim_logf(inst, fmi2Error, "fmi2GetFMUstate refused: FMUstate is NULL");
    }
    begin(c);
    status = finish(inst, inner.fmi2GetFMUstate(inst->component, &fresh), 0);
    return hand_out_state(inst, status, fresh, state, instance_time(inst));
}

EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    Instance *inst = c;
    fmi2Status status;
    long index;
    CHECK(c, "fmi2SetFMUstate");
    index = state ? state_index(inst, state) : -1;
    if (index < 0) {           /* NULL, freed, or another instance's: pythonfmu crashed or was fmi2Fatal */
        return shim_logf(inst, fmi2Error, "fmi2SetFMUstate refused: %s", state ? "not a state of this instance "
                  "(freed, or another instance's)" : "FMUstate is NULL");
    }
    begin(c);
    status = finish(inst, inner.fmi2SetFMUstate(inst->component, state), 0);
    if (status <= fmi2Warning && inst->phase == PHASE_INITIALIZED) inst->next_time = inst->state_times[index];
    return status;
}

EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    Instance *inst = c;
    fmi2Status status;
    long index;
    CHECK(c, "fmi2FreeFMUstate");
    if (state == NULL || *state == NULL) return fmi2OK;   /* FMI 2.0: nothing to free */
    index = state_index(inst, *state);
    if (index < 0) {
        return shim_logf(inst, fmi2Error, "fmi2FreeFMUstate refused: not a state of this instance (freed already?)");
    }
    begin(c);
    status = finish(inst, inner.fmi2FreeFMUstate(inst->component, state), 0);
    forget_state(inst, index);
    *state = NULL;
    return status;
}

EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    CHECK(c, "fmi2SerializedFMUstateSize");
    if (size == NULL || state == NULL || state_index(c, state) < 0) {
        return shim_logf(c, fmi2Error, "fmi2SerializedFMUstateSize refused: %s", size == NULL ? "size is NULL" :
                  state == NULL ? "FMUstate is NULL" : "not a state of this instance");
    }
    FORWARD(fmi2SerializedFMUstateSize, 0, state, size);
}
EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size)
{
    CHECK(c, "fmi2SerializeFMUstate");
    if (bytes == NULL || state == NULL || state_index(c, state) < 0) {
        return shim_logf(c, fmi2Error, "fmi2SerializeFMUstate refused: %s", bytes == NULL ? "the buffer is NULL" :
                  state == NULL ? "FMUstate is NULL" : "not a state of this instance");
    }
    FORWARD(fmi2SerializeFMUstate, 0, state, bytes, size);
}
EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state)
{
    Instance *inst = c;
    fmi2FMUstate fresh = NULL;
    fmi2Status status;
    CHECK(c, "fmi2DeSerializeFMUstate");
    if (state == NULL || (bytes == NULL && size > 0)) {
        return shim_logf(inst, fmi2Error, "fmi2DeSerializeFMUstate refused: %s", state == NULL ? "FMUstate is NULL" :
                  "the buffer is NULL");
    }
    begin(c);
    status = finish(inst, inner.fmi2DeSerializeFMUstate(inst->component, bytes, size, &fresh), 0);
    return hand_out_state(inst, status, fresh, state, NAN);   /* its time is not known here */
}
EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[], size_t nUnknown,
                                               const fmi2ValueReference vKnown[], size_t nKnown,
                                               const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{ FORWARD(fmi2GetDirectionalDerivative, 0, vUnknown, nUnknown, vKnown, nKnown, dvKnown, dvUnknown); }
EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                              const fmi2Integer order[], const fmi2Real value[])
{ FORWARD(fmi2SetRealInputDerivatives, 0, vr, nvr, order, value); }
EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                               const fmi2Integer order[], fmi2Real value[])
{ FORWARD(fmi2GetRealOutputDerivatives, 0, vr, nvr, order, value); }
EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                             fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    Instance *inst = c;
    fmi2Status status;
    double expected;
    CHECK(c, "fmi2DoStep");
    inst->stepped = 1;     /* from here on an error is one (libcosim reports a failed doStep) */
    IN_PHASE(c, "fmi2DoStep", BIT(PHASE_INITIALIZED));   /* not fmi2Discard: nothing to retry */
    if (inst->deferred) {
        return shim_logf(inst, fmi2Error, "fmi2DoStep refused: %s (a problem before the first doStep, "
                  "reported then as a warning for libcosim)", inst->deferred);
    }
    expected = inst->next_time;
    if (expected == expected && currentCommunicationPoint - currentCommunicationPoint == 0.0
        && magnitude(currentCommunicationPoint - expected) > 1e-9 * (magnitude(expected) > 1.0 ? magnitude(expected) : 1.0)) {
        return shim_logf(inst, fmi2Error, "fmi2DoStep refused: currentCommunicationPoint %.17g s is not the time of "
                  "the instance, %.17g s (a step %s)", currentCommunicationPoint, expected,
                  currentCommunicationPoint > expected ? "skips ahead" : "goes back without fmi2SetFMUstate");
    }
    begin(c);
    status = finish(inst, inner.fmi2DoStep(inst->component, currentCommunicationPoint, communicationStepSize,
                                            noSetFMUStatePriorToCurrentPoint), 1);
    if (status <= fmi2Warning) inst->next_time = currentCommunicationPoint + communicationStepSize;
    return status;
}
EXPORT fmi2Status fmi2CancelStep(fmi2Component c) { FORWARD(fmi2CancelStep, 0); }
EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{ FORWARD(fmi2GetStatus, 0, s, value); }
EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{ FORWARD(fmi2GetRealStatus, 0, s, value); }
EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{ FORWARD(fmi2GetIntegerStatus, 0, s, value); }
EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{ FORWARD(fmi2GetBooleanStatus, 0, s, value); }
EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{ FORWARD(fmi2GetStringStatus, 0, s, value); }
