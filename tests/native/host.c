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

#define CHECK(call) do { if ((call) > 1) { printf("%s failed\n", #call); return 4; } } while (0)

static int run2(void *h, const char *guid, const char *resources, long n, double step)
{
    fmi2CallbackFunctions cb = {logger2, calloc, free, NULL, NULL};
    fmi2InstantiateTYPE *inst = (fmi2InstantiateTYPE *)symbol(h, "fmi2Instantiate");
    fmi2SetupExperimentTYPE *setup = (fmi2SetupExperimentTYPE *)symbol(h, "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE *enter =
        (fmi2EnterInitializationModeTYPE *)symbol(h, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *leave =
        (fmi2ExitInitializationModeTYPE *)symbol(h, "fmi2ExitInitializationMode");
    fmi2SetRealTYPE *set = (fmi2SetRealTYPE *)symbol(h, "fmi2SetReal");
    fmi2GetRealTYPE *get = (fmi2GetRealTYPE *)symbol(h, "fmi2GetReal");
    fmi2DoStepTYPE *dostep = (fmi2DoStepTYPE *)symbol(h, "fmi2DoStep");
    fmi2TerminateTYPE *term = (fmi2TerminateTYPE *)symbol(h, "fmi2Terminate");
    fmi2FreeInstanceTYPE *freei = (fmi2FreeInstanceTYPE *)symbol(h, "fmi2FreeInstance");
    fmi2Component c = inst("native", fmi2CoSimulation, guid, resources, &cb, fmi2False, fmi2True);
    if (!c) {
        printf("fmi2Instantiate failed\n");
        return 3;
    }
    CHECK(set(c, params.vr, params.n, params.val));
    CHECK(set(c, inputs.vr, inputs.n, ramp(0)));
    CHECK(setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    CHECK(enter(c));
    CHECK(leave(c));
    CHECK(get(c, outputs.vr, outputs.n, outputs.val));
    print_row(0.0);
    for (long k = 0; k < n; k++) {
        CHECK(set(c, inputs.vr, inputs.n, ramp(k)));
        CHECK(dostep(c, (double)k * step, step, fmi2True));
        CHECK(get(c, outputs.vr, outputs.n, outputs.val));
        print_row((double)(k + 1) * step);
    }
    CHECK(term(c));
    freei(c);
    return 0;
}

static int run3(void *h, const char *token, const char *resources, long n, double step)
{
    fmi3InstantiateCoSimulationTYPE *inst =
        (fmi3InstantiateCoSimulationTYPE *)symbol(h, "fmi3InstantiateCoSimulation");
    fmi3EnterInitializationModeTYPE *enter =
        (fmi3EnterInitializationModeTYPE *)symbol(h, "fmi3EnterInitializationMode");
    fmi3ExitInitializationModeTYPE *leave =
        (fmi3ExitInitializationModeTYPE *)symbol(h, "fmi3ExitInitializationMode");
    fmi3SetFloat64TYPE *set = (fmi3SetFloat64TYPE *)symbol(h, "fmi3SetFloat64");
    fmi3GetFloat64TYPE *get = (fmi3GetFloat64TYPE *)symbol(h, "fmi3GetFloat64");
    fmi3DoStepTYPE *dostep = (fmi3DoStepTYPE *)symbol(h, "fmi3DoStep");
    fmi3TerminateTYPE *term = (fmi3TerminateTYPE *)symbol(h, "fmi3Terminate");
    fmi3FreeInstanceTYPE *freei = (fmi3FreeInstanceTYPE *)symbol(h, "fmi3FreeInstance");
    fmi3Boolean event, terminate, early;
    fmi3Float64 last;
    fmi3Instance c = inst("native", token, resources, fmi3False, fmi3True, fmi3False,
                          fmi3False, NULL, 0, NULL, logger3, NULL);
    if (!c) {
        printf("fmi3InstantiateCoSimulation failed\n");
        return 3;
    }
    CHECK(set(c, params.vr, params.n, params.val, params.n));
    CHECK(set(c, inputs.vr, inputs.n, ramp(0), inputs.n));
    CHECK(enter(c, fmi3False, 0.0, 0.0, fmi3False, 0.0));
    CHECK(leave(c));
    CHECK(get(c, outputs.vr, outputs.n, outputs.val, outputs.n));
    print_row(0.0);
    for (long k = 0; k < n; k++) {
        CHECK(set(c, inputs.vr, inputs.n, ramp(k), inputs.n));
        CHECK(dostep(c, (double)k * step, step, fmi3True, &event, &terminate, &early, &last));
        CHECK(get(c, outputs.vr, outputs.n, outputs.val, outputs.n));
        print_row((double)(k + 1) * step);
    }
    CHECK(term(c));
    freei(c);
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
    if (strcmp(argv[1], "3") == 0)
        return run3(h, argv[3], argv[4], atol(argv[5]), strtod(argv[6], NULL));
    return run2(h, argv[3], argv[4], atol(argv[5]), strtod(argv[6], NULL));
}
