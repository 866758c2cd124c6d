/* A native FMI co-simulation host with no Python of its own, for
   tests/test_native_host.py: loads an FMU's binary with dlopen, sets the given Float64
   (Real) inputs before initialization and before every step, steps N times by H from
   t = 0 and prints the given outputs after initialization and after every step, one
   line per point, every number in C99 hex (%a), so the test compares them bit for bit.
   Input i is a ramp: before step k (and before initialization, k = 0) it is set to
   base_i + k * slope_i. Float64 (Real) parameters are set once, after instantiation.

   Usage: host 2|3 BINARY GUID|TOKEN RESOURCES N H PARAMETERS INPUTS OUTPUTS
     RESOURCES  FMI 2.0: the resources/ folder's file: URI; FMI 3.0: its path
     PARAMETERS vr=value,vr=value (or -)      INPUTS  vr=base:slope,... (or -)
     OUTPUTS    vr,vr,... (or -)
   Exit status: 2 dlopen failed, 3 instantiation failed, 4 an FMI call failed.
   Compiled with fmpy's FMI headers (c-code), so its calls are typed by the standard. */
#define _POSIX_C_SOURCE 200809L
#include "fmi2FunctionTypes.h"
#include "fmi3FunctionTypes.h"

#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MAXV 64

struct values { unsigned vr[MAXV]; double val[MAXV], slope[MAXV]; size_t n; };
static struct values params, inputs, outputs;

static void logger2(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                    fmi2String category, fmi2String message, ...)
{
    va_list ap;
    (void)env;
    (void)category;
    va_start(ap, message);
    fprintf(stderr, "[%s %d] ", name, (int)status);
    vfprintf(stderr, message, ap);
    fprintf(stderr, "\n");
    va_end(ap);
}

static void logger3(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                    fmi3String message)
{
    (void)env;
    (void)category;
    fprintf(stderr, "[native %d] %s\n", (int)status, message);
}

static void *symbol(void *h, const char *name)
{
    void *f = dlsym(h, name);
    if (!f) {
        printf("no %s in the FMU's binary\n", name);
        exit(4);
    }
    return f;
}

/* "vr=value[:slope],..." (with_values) or "vr,vr" into v */
static void parse(const char *text, struct values *v, int with_values)
{
    char *copy = strdup(text), *item, *save = NULL;
    if (strcmp(text, "-") == 0) {
        free(copy);
        return;
    }
    for (item = strtok_r(copy, ",", &save); item; item = strtok_r(NULL, ",", &save)) {
        char *eq = strchr(item, '=');
        if (v->n == MAXV || (with_values && !eq)) {
            fprintf(stderr, "host: more than %d variables, or one without =value\n", MAXV);
            exit(1);
        }
        char *colon = eq ? strchr(eq, ':') : NULL;
        v->vr[v->n] = (unsigned)strtoul(item, NULL, 10);
        v->val[v->n] = with_values ? strtod(eq + 1, NULL) : 0.0;
        v->slope[v->n++] = colon ? strtod(colon + 1, NULL) : 0.0;
    }
    free(copy);
}

/* the inputs of step k: base + k * slope */
static const double *ramp(long k)
{
    static double now[MAXV];
    for (size_t i = 0; i < inputs.n; i++)
        now[i] = inputs.val[i] + (double)k * inputs.slope[i];
    return now;
}

static void print_row(double t)
{
    printf("%a", t);
    for (size_t k = 0; k < outputs.n; k++)
        printf(" %a", outputs.val[k]);
    printf("\n");
}

/* one FMI version's calls behind one signature each; nonzero = an error status */
struct fmi {
    void *(*instantiate)(void *h, const char *token, const char *resources);
    int (*set)(void *c, const struct values *v, const double *val);
    int (*get)(void *c, struct values *v);
    int (*initialize)(void *c);          /* FMI 2.0's setup, enter and exit */
    int (*step)(void *c, double t, double h);
    int (*terminate)(void *c);           /* terminate, then free */
};

static void *fn[16];                     /* the FMU's functions, in the order of load */
#define F(k, TYPE) ((TYPE *)fn[k])

static void load(void *h, const char *const names[])
{
    for (int k = 0; names[k]; k++)
        fn[k] = symbol(h, names[k]);
}

static void *instantiate2(void *h, const char *guid, const char *resources)
{
    static fmi2CallbackFunctions cb = {logger2, calloc, free, NULL, NULL};
    static const char *const names[] = {"fmi2Instantiate", "fmi2SetReal", "fmi2GetReal",
        "fmi2SetupExperiment", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode",
        "fmi2DoStep", "fmi2Terminate", "fmi2FreeInstance", NULL};
    load(h, names);
    return F(0, fmi2InstantiateTYPE)("native", fmi2CoSimulation, guid, resources, &cb,
                                     fmi2False, fmi2True);
}

static int set2(void *c, const struct values *v, const double *val)
{
    return F(1, fmi2SetRealTYPE)(c, v->vr, v->n, val) > fmi2Warning;
}

static int get2(void *c, struct values *v)
{
    return F(2, fmi2GetRealTYPE)(c, v->vr, v->n, v->val) > fmi2Warning;
}

static int initialize2(void *c)
{
    return F(3, fmi2SetupExperimentTYPE)(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) > fmi2Warning
        || F(4, fmi2EnterInitializationModeTYPE)(c) > fmi2Warning
        || F(5, fmi2ExitInitializationModeTYPE)(c) > fmi2Warning;
}

static int step2(void *c, double t, double h)
{
    return F(6, fmi2DoStepTYPE)(c, t, h, fmi2True) > fmi2Warning;
}

static int terminate2(void *c)
{
    int bad = F(7, fmi2TerminateTYPE)(c) > fmi2Warning;
    F(8, fmi2FreeInstanceTYPE)(c);
    return bad;
}

static void *instantiate3(void *h, const char *token, const char *resources)
{
    static const char *const names[] = {"fmi3InstantiateCoSimulation", "fmi3SetFloat64",
        "fmi3GetFloat64", "fmi3EnterInitializationMode", "fmi3ExitInitializationMode",
        "fmi3DoStep", "fmi3Terminate", "fmi3FreeInstance", NULL};
    load(h, names);
    return F(0, fmi3InstantiateCoSimulationTYPE)("native", token, resources, fmi3False,
                                                 fmi3True, fmi3False, fmi3False, NULL, 0,
                                                 NULL, logger3, NULL);
}

static int set3(void *c, const struct values *v, const double *val)
{
    return F(1, fmi3SetFloat64TYPE)(c, v->vr, v->n, val, v->n) > fmi3Warning;
}

static int get3(void *c, struct values *v)
{
    return F(2, fmi3GetFloat64TYPE)(c, v->vr, v->n, v->val, v->n) > fmi3Warning;
}

static int initialize3(void *c)
{
    return F(3, fmi3EnterInitializationModeTYPE)(c, fmi3False, 0.0, 0.0, fmi3False, 0.0)
        > fmi3Warning || F(4, fmi3ExitInitializationModeTYPE)(c) > fmi3Warning;
}

static int step3(void *c, double t, double h)
{
    fmi3Boolean event, terminate, early;
    fmi3Float64 last;
    return F(5, fmi3DoStepTYPE)(c, t, h, fmi3True, &event, &terminate, &early, &last)
        > fmi3Warning;
}

static int terminate3(void *c)
{
    int bad = F(6, fmi3TerminateTYPE)(c) > fmi3Warning;
    F(7, fmi3FreeInstanceTYPE)(c);
    return bad;
}

static const struct fmi FMI2 = {instantiate2, set2, get2, initialize2, step2, terminate2};
static const struct fmi FMI3 = {instantiate3, set3, get3, initialize3, step3, terminate3};

#define CHECK(call) do { if (call) { printf("%s failed\n", #call); return 4; } } while (0)

static int run(const struct fmi *fmi, void *h, const char *token, const char *resources,
               long n, double step)
{
    void *c = fmi->instantiate(h, token, resources);
    if (!c) {
        printf("instantiation failed\n");
        return 3;
    }
    CHECK(fmi->set(c, &params, params.val));
    CHECK(fmi->set(c, &inputs, ramp(0)));
    CHECK(fmi->initialize(c));
    CHECK(fmi->get(c, &outputs));
    print_row(0.0);
    for (long k = 0; k < n; k++) {
        CHECK(fmi->set(c, &inputs, ramp(k)));
        CHECK(fmi->step(c, (double)k * step, step));
        CHECK(fmi->get(c, &outputs));
        print_row((double)(k + 1) * step);
    }
    CHECK(fmi->terminate(c));
    return 0;
}

int main(int argc, char **argv)
{
    void *h;
    if (argc != 10) {
        fprintf(stderr, "usage: host 2|3 BINARY GUID|TOKEN RESOURCES N H PARAMETERS INPUTS "
                "OUTPUTS\n");
        return 1;
    }
    parse(argv[7], &params, 1);
    parse(argv[8], &inputs, 1);
    parse(argv[9], &outputs, 0);
    h = dlopen(argv[2], RTLD_NOW | RTLD_LOCAL);
    if (!h) {
        printf("dlopen failed: %s\n", dlerror());
        return 2;
    }
    return run(strcmp(argv[1], "3") == 0 ? &FMI3 : &FMI2, h, argv[3], argv[4], atol(argv[5]),
               strtod(argv[6], NULL));
}
