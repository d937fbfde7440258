/* The FMU's Linux binary: an FMI 2.0 front for pythonfmu's library that checks what pythonfmu
 * cannot, so that no argument crashes the host.
 *
 * pythonfmu 0.7's C++ layer passes neither the GUID nor the FMU type to Python, takes every
 * string argument into std::string unchecked (NULL aborts the process), segfaults when the
 * resource location holds no slave module (its ctor releases an uninitialised pointer), frees
 * an instance or a state twice when asked twice, and turns every Python exception into
 * fmi2Fatal. This front refuses those arguments with a message, keeps a list of the live
 * instances and states, and returns fmi2Error instead of fmi2Fatal when the slave reported the
 * error itself and stayed usable (it calls quadcosim_instance_survived first). See
 * docs/internals.md, "pythonfmu and fmpy workarounds".
 *
 * Build (fmu_wrappers/pythonfmu_front.py): cc -shared -fPIC -DQCS_GUID='"{...}"'
 * -DQCS_INNER='"<modelIdentifier>_pythonfmu.so"' -I fmpy/c-code; pythonfmu's library lies
 * beside this one under QCS_INNER and is loaded at the first fmi2Instantiate.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "fmi2Functions.h"

#define EXPORT __attribute__((visibility("default")))
#define REASON_SIZE 1024

typedef struct Guard {
    fmi2Component inner;
    fmi2CallbackFunctions host;  /* the host's callbacks (a copy) */
    fmi2CallbackFunctions mine;  /* what pythonfmu gets: our logger, this guard as environment */
    char *name;
    int corrupted;  /* pythonfmu released the Python instance: only fmi2FreeInstance is left */
    struct Guard *next;
} Guard;

static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;
static Guard *live;             /* every instance not yet freed */
static fmi2FMUstate *states;    /* every state not yet freed, of any instance */
static size_t n_states, cap_states;
static void *inner_library;

static __thread int survived;   /* the slave reported this call's error and is still usable */
static __thread int refused;    /* fmi2DeSerializeFMUstate got bytes that hold no state */
static __thread char refusal[REASON_SIZE];

EXPORT void quadcosim_instance_survived(void) { survived = 1; }

EXPORT void quadcosim_state_refused(const char *reason)
{
    refused = 1;
    snprintf(refusal, sizeof refusal, "%s", reason ? reason : "");
}

/* --- the instance and state lists ------------------------------------------------------ */

static Guard *find(fmi2Component c)
{
    Guard *g;
    pthread_mutex_lock(&lock);
    for (g = live; g && g != c; g = g->next) {}
    pthread_mutex_unlock(&lock);
    return g;
}

static void unlink_guard(Guard *g)
{
    Guard **p;
    pthread_mutex_lock(&lock);
    for (p = &live; *p && *p != g; p = &(*p)->next) {}
    if (*p) *p = g->next;
    pthread_mutex_unlock(&lock);
}

static int add_state(fmi2FMUstate s)
{
    int ok = 1;
    pthread_mutex_lock(&lock);
    if (n_states == cap_states) {
        size_t cap = cap_states ? 2 * cap_states : 16;
        fmi2FMUstate *grown = realloc(states, cap * sizeof *states);
        if (grown) { states = grown; cap_states = cap; } else ok = 0;
    }
    if (ok) states[n_states++] = s;
    pthread_mutex_unlock(&lock);
    return ok;
}

/* 1 if `s` is a live state (removed from the list when `take`). */
static int has_state(fmi2FMUstate s, int take)
{
    size_t i;
    int found = 0;
    pthread_mutex_lock(&lock);
    for (i = 0; i < n_states; i++) {
        if (states[i] == s) {
            found = 1;
            if (take) states[i] = states[--n_states];
            break;
        }
    }
    pthread_mutex_unlock(&lock);
    return found;
}

/* --- messages ---------------------------------------------------------------------------- */

/* The host's logger takes a message as a printf format, as the slave's own messages are
 * written (a '%' doubled); a host that prints it as is (fmpy) shows the doubling. */
static void say(const fmi2CallbackFunctions *f, const char *name, fmi2Status s,
                const char *text)
{
    char format[2 * (REASON_SIZE + 256)];
    size_t n = 0;
    for (; *text && n + 2 < sizeof format; text++) {
        if (*text == '%') format[n++] = '%';
        format[n++] = *text;
    }
    format[n] = '\0';
    f->logger(f->componentEnvironment, name, s, "logStatusError", format);
}

static void refuse(Guard *g, const char *what, const char *why)
{
    char text[REASON_SIZE + 256];
    snprintf(text, sizeof text, "%s: %s: %s", g->name, what, why);
    say(&g->host, g->name, fmi2Error, text);
}

/* pythonfmu's messages, on to the host, but for its Fatal line about an error the slave
 * survived ("Fatal py exception encountered: [doStep] ... unknown error"): the slave has
 * logged that error itself, and the call returns fmi2Error. */
static void relay(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                  fmi2String category, fmi2String message, ...)
{
    Guard *g = env;
    if (status == fmi2Fatal && survived) return;
    if (g->host.logger) g->host.logger(g->host.componentEnvironment, name, status, category,
                                       message);
}

/* --- pythonfmu's library ---------------------------------------------------------------- */

#define INNER_FUNCTIONS(X) \
    X(fmi2Instantiate) X(fmi2FreeInstance) X(fmi2SetDebugLogging) X(fmi2SetupExperiment) \
    X(fmi2EnterInitializationMode) X(fmi2ExitInitializationMode) X(fmi2Terminate) \
    X(fmi2Reset) X(fmi2GetReal) X(fmi2GetInteger) X(fmi2GetBoolean) X(fmi2GetString) \
    X(fmi2SetReal) X(fmi2SetInteger) X(fmi2SetBoolean) X(fmi2SetString) X(fmi2GetFMUstate) \
    X(fmi2SetFMUstate) X(fmi2FreeFMUstate) X(fmi2SerializedFMUstateSize) \
    X(fmi2SerializeFMUstate) X(fmi2DeSerializeFMUstate) X(fmi2GetDirectionalDerivative) \
    X(fmi2SetRealInputDerivatives) X(fmi2GetRealOutputDerivatives) X(fmi2DoStep) \
    X(fmi2CancelStep) X(fmi2GetStatus) X(fmi2GetRealStatus) X(fmi2GetIntegerStatus) \
    X(fmi2GetBooleanStatus) X(fmi2GetStringStatus)

static struct {
#define FIELD(f) f##TYPE *f;
    INNER_FUNCTIONS(FIELD)
#undef FIELD
} py;

/* Load pythonfmu's library from beside this one; NULL, or the reason it failed. */
static const char *load_inner(void)
{
    static char why[REASON_SIZE];
    Dl_info self;
    char path[4096];
    char *slash;
    if (inner_library) return NULL;
    if (!dladdr((void *)load_inner, &self) || !self.dli_fname) return "cannot locate itself";
    snprintf(path, sizeof path, "%s", self.dli_fname);
    slash = strrchr(path, '/');
    snprintf(slash ? slash + 1 : path, sizeof path - (slash ? (size_t)(slash + 1 - path) : 0),
             "%s", QCS_INNER);
    void *handle = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!handle) {
        snprintf(why, sizeof why, "cannot load pythonfmu's library: %s", dlerror());
        return why;
    }
#define BIND(f) \
    if (!(py.f = (f##TYPE *)dlsym(handle, #f))) { \
        snprintf(why, sizeof why, "pythonfmu's library has no %s", #f); \
        return why; \
    }
    INNER_FUNCTIONS(BIND)
#undef BIND
    inner_library = handle;
    return NULL;
}

EXPORT void finalizePythonInterpreter(void)
{
    void (*finalize)(void);
    if (!inner_library) return;
    finalize = (void (*)(void))dlsym(inner_library, "finalizePythonInterpreter");
    if (finalize) finalize();
}

/* --- instantiation ---------------------------------------------------------------------- */

static int hex(char c)
{
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* The folder of a file URI (file:/p, file:///p, file://localhost/p), percent-decoded into
 * `out`; 0 when it is no such URI. pythonfmu itself strips "file://" and decodes only %20. */
static int uri_to_path(const char *uri, char *out, size_t size)
{
    const char *p;
    size_t n = 0;
    if (strncmp(uri, "file:", 5) != 0) return 0;
    p = uri + 5;
    if (strncmp(p, "//localhost/", 12) == 0) p += 11;
    else if (strncmp(p, "///", 3) == 0) p += 2;
    else if (p[0] != '/' || p[1] == '/') return 0;
    for (; *p && n + 1 < size; p++) {
        if (*p == '%' && hex(p[1]) >= 0 && hex(p[2]) >= 0) {
            out[n++] = (char)(hex(p[1]) * 16 + hex(p[2]));
            p += 2;
        } else {
            out[n++] = *p;
        }
    }
    out[n] = '\0';
    return *p == '\0' && strlen(out) == n && n > 0;
}

/* 1 if resources/slavemodule.txt names a resources/<module>.py (read as pythonfmu reads it:
 * the first line); pythonfmu crashes when its import fails there. */
static int slave_module_found(const char *resources, char *buffer, size_t size)
{
    char line[256];
    FILE *f;
    snprintf(buffer, size, "%s/slavemodule.txt", resources);
    if (!(f = fopen(buffer, "r"))) return 0;
    if (!fgets(line, sizeof line, f)) line[0] = '\0';
    fclose(f);
    line[strcspn(line, "\n")] = '\0';
    if (!line[0]) return 0;
    snprintf(buffer, size, "%s/%s.py", resources, line);
    return access(buffer, R_OK) == 0;
}

/* Why the arguments cannot make an instance (NULL: they can); `path` gets the resources. */
static const char *instantiate_problem(fmi2Type type, fmi2String guid, fmi2String location,
                                       char *path, size_t size)
{
    static __thread char why[REASON_SIZE];
    char module[4200];
    if (type != fmi2CoSimulation)
        return "this FMU implements co-simulation only (fmuType must be fmi2CoSimulation)";
    if (!guid || strcmp(guid, QCS_GUID) != 0) {
        snprintf(why, sizeof why, "fmuGUID %.200s is not this FMU's %s: the modelDescription.xml "
                 "read and this binary come from different FMUs or builds",
                 guid ? guid : "(null)", QCS_GUID);
        return why;
    }
    if (!location || !uri_to_path(location, path, size)) {
        snprintf(why, sizeof why, "fmuResourceLocation %.300s is not a file URI of a folder "
                 "(file:///...)", location ? (*location ? location : "\"\"") : "(null)");
        return why;
    }
    if (!slave_module_found(path, module, sizeof module)) {
        snprintf(why, sizeof why, "fmuResourceLocation %.300s holds no slavemodule.txt naming a "
                 "module beside it: it is not this FMU's resources folder", location);
        return why;
    }
    return NULL;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                              fmi2String location, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    char path[4096];
    const char *problem;
    Guard *g;
    if (!functions || !functions->logger) return NULL;  /* nowhere to say why */
    if (!name || !*name) {
        say(functions, "?", fmi2Error, "fmi2Instantiate: instanceName must be a non-empty "
            "string");
        return NULL;
    }
    problem = instantiate_problem(type, guid, location, path, sizeof path);
    if (!problem) problem = load_inner();
    if (problem) {
        char text[REASON_SIZE + 256];
        snprintf(text, sizeof text, "%s: fmi2Instantiate: %s", name, problem);
        say(functions, name, fmi2Error, text);
        return NULL;
    }
    g = calloc(1, sizeof *g);
    if (!g || !(g->name = strdup(name))) {
        free(g);
        say(functions, name, fmi2Error, "fmi2Instantiate: out of memory");
        return NULL;
    }
    g->host = *functions;
    g->mine = *functions;
    g->mine.logger = relay;
    g->mine.componentEnvironment = g;
    /* the resources as a plain path: pythonfmu takes it as is (it decodes only %20 of a URI) */
    g->inner = py.fmi2Instantiate(name, type, guid, path, &g->mine, visible, loggingOn);
    if (!g->inner) {
        free(g->name);
        free(g);
        return NULL;
    }
    pthread_mutex_lock(&lock);
    g->next = live;
    live = g;
    pthread_mutex_unlock(&lock);
    return g;
}

void fmi2FreeInstance(fmi2Component c)
{
    Guard *g = find(c);
    if (!g) return;  /* NULL, freed already, or never ours */
    unlink_guard(g);
    if (!g->corrupted) py.fmi2FreeInstance(g->inner);  /* a corrupted one would be freed twice */
    free(g->name);
    free(g);
}

/* --- every other call: the instance must be live, pointers where values go ---------------- */

static fmi2Status settle(Guard *g, fmi2Status status)
{
    if (status == fmi2Fatal) {
        if (survived) return fmi2Error;
        g->corrupted = 1;
    }
    return status;
}

#define ENTER(c, what) \
    Guard *g = find(c); \
    if (!g) return fmi2Error; /* no live instance: no logger to tell */ \
    if (g->corrupted) { \
        refuse(g, what, "the instance failed fatally before; only fmi2FreeInstance is left"); \
        return fmi2Fatal; \
    } \
    survived = 0

#define NEED(cond, what, why) \
    if (!(cond)) { refuse(g, what, why); return fmi2Error; }

#define FORWARD(what, call) \
    do { ENTER(c, what); return settle(g, call); } while (0)

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n,
                               const fmi2String categories[])
{
    ENTER(c, "fmi2SetDebugLogging");
    NEED(n == 0 || categories, "fmi2SetDebugLogging", "categories is NULL");
    for (size_t i = 0; i < n; i++) NEED(categories[i], "fmi2SetDebugLogging", "a category is NULL");
    return settle(g, py.fmi2SetDebugLogging(g->inner, on, n, categories));
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined,
                               fmi2Real stopTime)
{
    FORWARD("fmi2SetupExperiment", py.fmi2SetupExperiment(g->inner, toleranceDefined, tolerance,
                                                         startTime, stopTimeDefined, stopTime));
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    FORWARD("fmi2EnterInitializationMode", py.fmi2EnterInitializationMode(g->inner));
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    FORWARD("fmi2ExitInitializationMode", py.fmi2ExitInitializationMode(g->inner));
}

fmi2Status fmi2Terminate(fmi2Component c) { FORWARD("fmi2Terminate", py.fmi2Terminate(g->inner)); }

fmi2Status fmi2Reset(fmi2Component c) { FORWARD("fmi2Reset", py.fmi2Reset(g->inner)); }

#define ACCESS(function, type) \
    fmi2Status function(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, type value[]) \
    { \
        ENTER(c, #function); \
        NEED(nvr == 0 || (vr && value), #function, "vr or value is NULL"); \
        NEED(nvr <= 0x7fffffff, #function, "nvr is larger than any FMU's variable count"); \
        return settle(g, py.function(g->inner, vr, nvr, value)); \
    }

ACCESS(fmi2GetReal, fmi2Real)
ACCESS(fmi2GetInteger, fmi2Integer)
ACCESS(fmi2GetBoolean, fmi2Boolean)
ACCESS(fmi2GetString, fmi2String)
ACCESS(fmi2SetReal, const fmi2Real)
ACCESS(fmi2SetInteger, const fmi2Integer)
ACCESS(fmi2SetBoolean, const fmi2Boolean)

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[])
{
    ENTER(c, "fmi2SetString");
    NEED(nvr == 0 || (vr && value), "fmi2SetString", "vr or value is NULL");
    for (size_t i = 0; i < nvr; i++) NEED(value[i], "fmi2SetString", "a value is NULL");
    return settle(g, py.fmi2SetString(g->inner, vr, nvr, value));
}

/* --- FMU states: only those handed out and not yet freed ---------------------------------- */

#define NOT_A_STATE "the state was freed already, or is no state this FMU handed out"

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    fmi2Status status;
    ENTER(c, "fmi2GetFMUstate");
    NEED(state, "fmi2GetFMUstate", "the FMUstate pointer is NULL");
    status = settle(g, py.fmi2GetFMUstate(g->inner, state));
    if (status <= fmi2Warning && !add_state(*state)) {
        py.fmi2FreeFMUstate(g->inner, state);
        *state = NULL;
        refuse(g, "fmi2GetFMUstate", "out of memory");
        return fmi2Error;
    }
    return status;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    ENTER(c, "fmi2SetFMUstate");
    NEED(state && has_state(state, 0), "fmi2SetFMUstate", NOT_A_STATE);
    return settle(g, py.fmi2SetFMUstate(g->inner, state));
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    ENTER(c, "fmi2FreeFMUstate");
    if (!state || !*state) return fmi2OK;  /* FMI 2.0: a NULL state is ignored */
    NEED(has_state(*state, 1), "fmi2FreeFMUstate", NOT_A_STATE);
    fmi2Status status = settle(g, py.fmi2FreeFMUstate(g->inner, state));
    *state = NULL;
    return status;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    ENTER(c, "fmi2SerializedFMUstateSize");
    NEED(size, "fmi2SerializedFMUstateSize", "the size pointer is NULL");
    NEED(state && has_state(state, 0), "fmi2SerializedFMUstateSize", NOT_A_STATE);
    return settle(g, py.fmi2SerializedFMUstateSize(g->inner, state, size));
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[],
                                 size_t size)
{
    size_t needed = 0;
    fmi2Status status;
    ENTER(c, "fmi2SerializeFMUstate");
    NEED(state && has_state(state, 0), "fmi2SerializeFMUstate", NOT_A_STATE);
    status = settle(g, py.fmi2SerializedFMUstateSize(g->inner, state, &needed));
    if (status > fmi2Warning) return status;
    /* pythonfmu copies `size` bytes out of a buffer of `needed` */
    NEED(size == needed && (bytes || size == 0), "fmi2SerializeFMUstate",
         "size must be what fmi2SerializedFMUstateSize gave, and bytes a buffer that long");
    return settle(g, py.fmi2SerializeFMUstate(g->inner, state, bytes, size));
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                   fmi2FMUstate *state)
{
    fmi2Status status;
    ENTER(c, "fmi2DeSerializeFMUstate");
    NEED(state && (bytes || size == 0), "fmi2DeSerializeFMUstate", "bytes or FMUstate is NULL");
    refused = 0;
    status = settle(g, py.fmi2DeSerializeFMUstate(g->inner, bytes, size, state));
    if (status > fmi2Warning) return status;
    if (refused || !add_state(*state)) {
        py.fmi2FreeFMUstate(g->inner, state);
        *state = NULL;
        refuse(g, "fmi2DeSerializeFMUstate", refused ? refusal : "out of memory");
        return fmi2Error;
    }
    return status;
}

/* --- the rest ----------------------------------------------------------------------------- */

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[],
                                        size_t nUnknown, const fmi2ValueReference vKnown[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[])
{
    FORWARD("fmi2GetDirectionalDerivative",
            py.fmi2GetDirectionalDerivative(g->inner, vUnknown, nUnknown, vKnown, nKnown,
                                            dvKnown, dvUnknown));
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[])
{
    FORWARD("fmi2SetRealInputDerivatives",
            py.fmi2SetRealInputDerivatives(g->inner, vr, nvr, order, value));
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[])
{
    FORWARD("fmi2GetRealOutputDerivatives",
            py.fmi2GetRealOutputDerivatives(g->inner, vr, nvr, order, value));
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior)
{
    FORWARD("fmi2DoStep", py.fmi2DoStep(g->inner, t, h, noSetPrior));
}

fmi2Status fmi2CancelStep(fmi2Component c) { FORWARD("fmi2CancelStep", py.fmi2CancelStep(g->inner)); }

#define STATUS(function, type) \
    fmi2Status function(fmi2Component c, const fmi2StatusKind s, type *value) \
    { \
        ENTER(c, #function); \
        NEED(value, #function, "value is NULL"); \
        return settle(g, py.function(g->inner, s, value)); \
    }

STATUS(fmi2GetStatus, fmi2Status)
STATUS(fmi2GetRealStatus, fmi2Real)
STATUS(fmi2GetIntegerStatus, fmi2Integer)
STATUS(fmi2GetBooleanStatus, fmi2Boolean)
STATUS(fmi2GetStringStatus, fmi2String)

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }
