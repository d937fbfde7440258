/* host.c - a minimal FMI 2.0 co-simulation host in C, with no FMI headers and no libraries
 * beyond libc and libdl: the kind of program OMSimulator, libcosim or a Simulink S-function is
 * at its core, reduced to the calls every one of them makes.
 *
 *   cc -std=c99 -O2 -o fmi2host host.c -ldl
 *   unzip -q -o QuadrotorPlant.fmu -d plant
 *   LD_PRELOAD=/path/to/libpython3.X.so.1.0 ./fmi2host plant job.txt > trajectory.txt
 *
 * FMU_DIR is an unzipped FMU. The host reads FMU_DIR/modelDescription.xml for the model
 * identifier, the GUID and the variables (name -> value reference and type), loads
 * FMU_DIR/binaries/linux64/<modelIdentifier>.so with dlopen and calls, in this order:
 * fmi2Instantiate (logger printing every message to stderr), fmi2Set* for every `parameter`,
 * fmi2SetupExperiment, fmi2EnterInitializationMode, fmi2ExitInitializationMode, then per step
 * fmi2Set* for every `input`, fmi2DoStep(t_k, h) with t_k = start + k h, fmi2Get* for every
 * `output`; finally fmi2Terminate, fmi2FreeInstance and dlclose.
 *
 * JOB is a text file, one directive per line ('#' starts a comment):
 *   parameter NAME VALUE   set once, after instantiation, before initialization
 *   input NAME VALUE       set before every step (held constant here)
 *   output NAME            printed after initialization and after every step
 *   start T                start time (default 0)
 *   step H                 communication step (default 0.001)
 *   steps N                number of steps (default 10)
 * VALUE is a number (Real, Integer) or true/false (Boolean).
 *
 * stdout: a header line "# time NAME...", then one line per instant, "t v1 v2 ...", each
 * number printed with %.17g (so it reads back bit for bit). Exit status 0 on success, 1 when an
 * FMI call fails, 2 for a bad command line, job or FMU.
 *
 * pythonfmu FMUs do not link libpython; outside a Python process libpython must be loaded
 * first (LD_PRELOAD, see docs/importing.md). pythonfmu passes log messages as plain text (never
 * with format arguments), so the logger prints them verbatim instead of through vprintf.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <limits.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* --- the FMI 2.0 types and function signatures this host uses (fmi2FunctionTypes.h) ----- */
typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef const char *fmi2String;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;

typedef struct {
    void (*logger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

typedef const char *(*fmi2GetVersionTYPE)(void);
typedef fmi2Component (*fmi2InstantiateTYPE)(fmi2String, fmi2Type, fmi2String, fmi2String,
                                             const fmi2CallbackFunctions *, fmi2Boolean,
                                             fmi2Boolean);
typedef void (*fmi2FreeInstanceTYPE)(fmi2Component);
typedef fmi2Status (*fmi2SetupExperimentTYPE)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real,
                                              fmi2Boolean, fmi2Real);
typedef fmi2Status (*fmi2ComponentTYPE)(fmi2Component); /* enter/exit init, terminate */
typedef fmi2Status (*fmi2GetRealTYPE)(fmi2Component, const fmi2ValueReference *, size_t,
                                      fmi2Real *);
typedef fmi2Status (*fmi2SetRealTYPE)(fmi2Component, const fmi2ValueReference *, size_t,
                                      const fmi2Real *);
typedef fmi2Status (*fmi2GetIntegerTYPE)(fmi2Component, const fmi2ValueReference *, size_t,
                                         fmi2Integer *);
typedef fmi2Status (*fmi2SetIntegerTYPE)(fmi2Component, const fmi2ValueReference *, size_t,
                                         const fmi2Integer *);
typedef fmi2Status (*fmi2DoStepTYPE)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);

static const char *STATUS[] = {"OK", "Warning", "Discard", "Error", "Fatal", "Pending"};

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env;
    fprintf(stderr, "[%s] %s %s: %s\n", instance ? instance : "?",
            (unsigned)status < 6 ? STATUS[status] : "?", category ? category : "-",
            message ? message : "");
}

/* --- modelDescription.xml: just enough to map names to value references --------------- */
enum { REAL, INTEGER, BOOLEAN, OTHER };

typedef struct {
    char name[256];
    fmi2ValueReference vr;
    int type;
} Variable;

static char *read_file(const char *path) {
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *text = malloc((size_t)n + 1);
    if (text && fread(text, 1, (size_t)n, f) != (size_t)n) {
        free(text);
        text = NULL;
    }
    if (text) text[n] = '\0';
    fclose(f);
    return text;
}

/* The value of attribute `name` in the start tag beginning at `tag` (up to its '>'), copied
 * into out; attributes are walked one by one so a value containing name="..." cannot fool it. */
static int attribute(const char *tag, const char *name, char *out, size_t size) {
    const char *p = tag + 1, *end = strchr(tag, '>');
    while (*p && *p != ' ' && *p != '\t' && *p != '\n' && *p != '\r' && p < end) p++;
    while (p && p < end) {
        while (p < end && strchr(" \t\r\n", *p)) p++;
        const char *eq = strchr(p, '=');
        if (!eq || eq > end) return 0;
        size_t len = (size_t)(eq - p);
        while (len && strchr(" \t\r\n", p[len - 1])) len--;
        const char *q = eq + 1;
        while (*q && strchr(" \t\r\n", *q)) q++;
        char quote = *q;
        if (quote != '"' && quote != '\'') return 0;
        const char *close = strchr(q + 1, quote);
        if (!close) return 0;
        if (len == strlen(name) && strncmp(p, name, len) == 0) {
            size_t n = (size_t)(close - q - 1);
            if (n >= size) return 0;
            memcpy(out, q + 1, n);
            out[n] = '\0';
            return 1;
        }
        p = close + 1;
    }
    return 0;
}

static Variable *variables;
static size_t n_variables;

static int read_description(const char *xml, char *guid, char *identifier) {
    const char *root = strstr(xml, "<fmiModelDescription");
    const char *cs = strstr(xml, "<CoSimulation");
    if (!root || !cs || !attribute(root, "guid", guid, 128) ||
        !attribute(cs, "modelIdentifier", identifier, 256))
        return 0;
    for (const char *p = strstr(xml, "<ScalarVariable"); p; p = strstr(p + 1, "<ScalarVariable"))
        n_variables++;
    variables = calloc(n_variables ? n_variables : 1, sizeof(Variable));
    size_t i = 0;
    char vr[32];
    for (const char *p = strstr(xml, "<ScalarVariable"); p; p = strstr(p + 1, "<ScalarVariable")) {
        Variable *v = &variables[i++];
        if (!attribute(p, "name", v->name, sizeof v->name) ||
            !attribute(p, "valueReference", vr, sizeof vr))
            return 0;
        v->vr = (fmi2ValueReference)strtoul(vr, NULL, 10);
        const char *child = strchr(strchr(p, '>'), '<') + 1;
        v->type = strncmp(child, "Real", 4) == 0 ? REAL
                  : strncmp(child, "Integer", 7) == 0 || strncmp(child, "Enumeration", 11) == 0
                      ? INTEGER
                  : strncmp(child, "Boolean", 7) == 0 ? BOOLEAN
                                                       : OTHER;
    }
    return 1;
}

static Variable *lookup(const char *name) {
    for (size_t i = 0; i < n_variables; i++)
        if (strcmp(variables[i].name, name) == 0) return &variables[i];
    return NULL;
}

/* --- the job ---------------------------------------------------------------------------- */
typedef struct {
    Variable *variable;
    double value;
} Assignment;

typedef struct {
    Assignment parameters[256], inputs[256];
    Variable *outputs[256];
    size_t n_parameters, n_inputs, n_outputs;
    double start, step;
    long steps;
} Job;

static int parse_value(const char *text, double *value) {
    char *end;
    if (strcmp(text, "true") == 0) *value = 1.0;
    else if (strcmp(text, "false") == 0) *value = 0.0;
    else {
        *value = strtod(text, &end);
        if (end == text || *end) return 0;
    }
    return 1;
}

static int read_job(const char *path, Job *job) {
    FILE *f = fopen(path, "r");
    if (!f) {
        fprintf(stderr, "host: cannot open job file %s\n", path);
        return 0;
    }
    char line[1024];
    int number = 0, ok = 1;
    job->start = 0.0;
    job->step = 1e-3;
    job->steps = 10;
    while (ok && fgets(line, sizeof line, f)) {
        number++;
        char *hash = strchr(line, '#');
        if (hash) *hash = '\0';
        char key[64], name[256], value[128], extra[2];
        int n = sscanf(line, "%63s %255s %127s %1s", key, name, value, extra);
        if (n <= 0) continue;
        Variable *v = n >= 2 ? lookup(name) : NULL;
        double x;
        if (strcmp(key, "start") == 0 && n == 2 && parse_value(name, &job->start)) continue;
        if (strcmp(key, "step") == 0 && n == 2 && parse_value(name, &job->step)) continue;
        if (strcmp(key, "steps") == 0 && n == 2) {
            job->steps = strtol(name, NULL, 10);
            continue;
        }
        if ((strcmp(key, "parameter") == 0 || strcmp(key, "input") == 0 ||
             strcmp(key, "output") == 0) && !v) {
            fprintf(stderr, "host: %s:%d: the FMU has no variable %s\n", path, number, name);
            ok = 0;
        } else if (v && v->type == OTHER) {
            fprintf(stderr, "host: %s:%d: %s is not Real, Integer or Boolean\n", path, number,
                    name);
            ok = 0;
        } else if (strcmp(key, "parameter") == 0 && n == 3 && parse_value(value, &x) &&
                   job->n_parameters < 256) {
            job->parameters[job->n_parameters++] = (Assignment){v, x};
        } else if (strcmp(key, "input") == 0 && n == 3 && parse_value(value, &x) &&
                   job->n_inputs < 256) {
            job->inputs[job->n_inputs++] = (Assignment){v, x};
        } else if (strcmp(key, "output") == 0 && n == 2 && job->n_outputs < 256) {
            job->outputs[job->n_outputs++] = v;
        } else {
            fprintf(stderr, "host: %s:%d: cannot read this line: %s\n", path, number, line);
            ok = 0;
        }
    }
    fclose(f);
    return ok;
}

/* --- the FMI calls ---------------------------------------------------------------------- */
static void *library;
static fmi2Component instance;
static fmi2SetRealTYPE setReal;
static fmi2GetRealTYPE getReal;
static fmi2SetIntegerTYPE setInteger;
static fmi2GetIntegerTYPE getInteger;
static fmi2SetIntegerTYPE setBoolean; /* fmi2Boolean is an int: same signature */
static fmi2GetIntegerTYPE getBoolean;

static void *symbol(const char *name) {
    void *f = dlsym(library, name);
    if (!f) {
        fprintf(stderr, "host: the FMU does not export %s\n", name);
        exit(2);
    }
    return f;
}

static int check(fmi2Status status, const char *call) {
    if (status == fmi2OK || status == fmi2Warning) return 1;
    fprintf(stderr, "host: %s returned %s\n", call,
            (unsigned)status < 6 ? STATUS[status] : "an unknown status");
    return 0;
}

static int assign(const Assignment *a) {
    fmi2ValueReference vr = a->variable->vr;
    if (a->variable->type == REAL) return check(setReal(instance, &vr, 1, &a->value), "fmi2SetReal");
    fmi2Integer i = (fmi2Integer)a->value;
    if (a->variable->type == INTEGER) return check(setInteger(instance, &vr, 1, &i), "fmi2SetInteger");
    return check(setBoolean(instance, &vr, 1, &i), "fmi2SetBoolean");
}

static int print_row(double t, const Job *job) {
    printf("%.17g", t);
    for (size_t i = 0; i < job->n_outputs; i++) {
        Variable *v = job->outputs[i];
        double x;
        fmi2Integer n;
        if (v->type == REAL) {
            if (!check(getReal(instance, &v->vr, 1, &x), "fmi2GetReal")) return 0;
        } else {
            fmi2Status s = v->type == INTEGER ? getInteger(instance, &v->vr, 1, &n)
                                              : getBoolean(instance, &v->vr, 1, &n);
            if (!check(s, v->type == INTEGER ? "fmi2GetInteger" : "fmi2GetBoolean")) return 0;
            x = n;
        }
        printf(" %.17g", x);
    }
    printf("\n");
    return 1;
}

int main(int argc, char **argv) {
    if (argc != 3) {
        fprintf(stderr, "usage: %s FMU_DIR JOB\n  FMU_DIR: an unzipped FMU; JOB: see host.c\n",
                argv[0]);
        return 2;
    }
    char root[PATH_MAX], path[PATH_MAX + 512], guid[128], identifier[256];
    if (!realpath(argv[1], root)) {
        fprintf(stderr, "host: no such folder %s\n", argv[1]);
        return 2;
    }
    snprintf(path, sizeof path, "%s/modelDescription.xml", root);
    char *xml = read_file(path);
    if (!xml || !read_description(xml, guid, identifier)) {
        fprintf(stderr, "host: cannot read %s\n", path);
        return 2;
    }
    free(xml);
    Job job = {0};
    if (!read_job(argv[2], &job)) return 2;

    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", root, identifier);
    library = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!library) {
        fprintf(stderr, "host: dlopen failed: %s\n", dlerror());
        return 2;
    }
    fmi2GetVersionTYPE getVersion = (fmi2GetVersionTYPE)symbol("fmi2GetVersion");
    fmi2InstantiateTYPE instantiate = (fmi2InstantiateTYPE)symbol("fmi2Instantiate");
    fmi2FreeInstanceTYPE freeInstance = (fmi2FreeInstanceTYPE)symbol("fmi2FreeInstance");
    fmi2SetupExperimentTYPE setupExperiment =
        (fmi2SetupExperimentTYPE)symbol("fmi2SetupExperiment");
    fmi2ComponentTYPE enterInit = (fmi2ComponentTYPE)symbol("fmi2EnterInitializationMode");
    fmi2ComponentTYPE exitInit = (fmi2ComponentTYPE)symbol("fmi2ExitInitializationMode");
    fmi2ComponentTYPE terminate = (fmi2ComponentTYPE)symbol("fmi2Terminate");
    fmi2DoStepTYPE doStep = (fmi2DoStepTYPE)symbol("fmi2DoStep");
    setReal = (fmi2SetRealTYPE)symbol("fmi2SetReal");
    getReal = (fmi2GetRealTYPE)symbol("fmi2GetReal");
    setInteger = (fmi2SetIntegerTYPE)symbol("fmi2SetInteger");
    getInteger = (fmi2GetIntegerTYPE)symbol("fmi2GetInteger");
    setBoolean = (fmi2SetIntegerTYPE)symbol("fmi2SetBoolean");
    getBoolean = (fmi2GetIntegerTYPE)symbol("fmi2GetBoolean");
    fprintf(stderr, "host: %s, FMI %s\n", identifier, getVersion());

    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    snprintf(path, sizeof path, "file://%s/resources", root);
    instance = instantiate("host", fmi2CoSimulation, guid, path, &callbacks, 0, 1);
    if (!instance) {
        fprintf(stderr, "host: fmi2Instantiate returned NULL\n");
        dlclose(library);
        return 1;
    }
    int ok = 1;
    for (size_t i = 0; ok && i < job.n_parameters; i++) ok = assign(&job.parameters[i]);
    ok = ok && check(setupExperiment(instance, 0, job.start, 0.0, 0, 0.0), "fmi2SetupExperiment");
    ok = ok && check(enterInit(instance), "fmi2EnterInitializationMode");
    ok = ok && check(exitInit(instance), "fmi2ExitInitializationMode");
    if (ok) {
        printf("# time");
        for (size_t i = 0; i < job.n_outputs; i++) printf(" %s", job.outputs[i]->name);
        printf("\n");
        ok = print_row(job.start, &job);
    }
    for (long k = 0; ok && k < job.steps; k++) {
        double t = job.start + (double)k * job.step;
        for (size_t i = 0; ok && i < job.n_inputs; i++) ok = assign(&job.inputs[i]);
        ok = ok && check(doStep(instance, t, job.step, 1), "fmi2DoStep");
        ok = ok && print_row(job.start + (double)(k + 1) * job.step, &job);
    }
    if (ok) ok = check(terminate(instance), "fmi2Terminate");
    freeInstance(instance);
    if (dlclose(library) != 0) {
        fprintf(stderr, "host: dlclose failed: %s\n", dlerror());
        ok = 0;
    }
    free(variables);
    fflush(stdout);
    return ok ? 0 : 1;
}
