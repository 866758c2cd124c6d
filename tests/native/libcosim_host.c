/* libcosim, the Open Simulation Platform's C++ co-simulation engine, in a native process
   with no Python of its own, for tests/test_native_host.py: its C API (libcosimc, the
   shared library libcosimpy's wheel ships) loads an SSP and its FMUs in this process,
   steps it N times, and after every step this prints every Real output of every
   component, one line per step, in C99 hex (%a); the first line names the columns
   (component.variable, components in libcosim's order).

   Usage: libcosim_host SSP N
   Exit status: 2 the SSP did not load, 3 a step failed.
   The few declarations below are those of libcosimc's cosim.h that this host calls. */
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#define SLAVE_NAME_MAX_SIZE 1024
#define COSIM_VARIABLE_TYPE_REAL 0
#define COSIM_VARIABLE_CAUSALITY_OUTPUT 2

typedef struct cosim_execution_s cosim_execution;
typedef struct cosim_observer_s cosim_observer;
typedef struct {
    char name[SLAVE_NAME_MAX_SIZE];
    int index;
} cosim_slave_info;
typedef struct {
    char name[SLAVE_NAME_MAX_SIZE];
    uint32_t reference;
    int type, causality, variability;
} cosim_variable_description;

cosim_execution *cosim_ssp_execution_create(const char *ssp, bool startTimeDefined,
                                            int64_t startTime);
cosim_observer *cosim_last_value_observer_create(void);
int cosim_execution_add_observer(cosim_execution *execution, cosim_observer *observer);
int cosim_execution_step(cosim_execution *execution, size_t numSteps);
const char *cosim_last_error_message(void);
size_t cosim_execution_get_num_slaves(cosim_execution *execution);
int cosim_execution_get_slave_infos(cosim_execution *execution, cosim_slave_info infos[],
                                    size_t numSlaves);
int cosim_slave_get_num_variables(cosim_execution *execution, int slave);
int cosim_slave_get_variables(cosim_execution *execution, int slave,
                              cosim_variable_description variables[], size_t numVariables);
int cosim_observer_slave_get_real(cosim_observer *observer, int slave,
                                  const uint32_t variables[], size_t nv, double values[]);
int cosim_execution_destroy(cosim_execution *execution);

struct column { int slave; uint32_t vr; };

int main(int argc, char **argv)
{
    cosim_execution *ex;
    cosim_observer *obs;
    cosim_slave_info *infos;
    struct column *cols = NULL;
    size_t n_slaves, n_cols = 0;
    long steps;
    if (argc != 3) {
        fprintf(stderr, "usage: libcosim_host SSP N\n");
        return 1;
    }
    steps = atol(argv[2]);
    ex = cosim_ssp_execution_create(argv[1], false, 0);
    if (!ex) {
        printf("the SSP did not load: %s\n", cosim_last_error_message());
        return 2;
    }
    obs = cosim_last_value_observer_create();
    cosim_execution_add_observer(ex, obs);
    n_slaves = cosim_execution_get_num_slaves(ex);
    infos = calloc(n_slaves, sizeof *infos);
    cosim_execution_get_slave_infos(ex, infos, n_slaves);
    printf("time");
    for (size_t s = 0; s < n_slaves; s++) {
        int nv = cosim_slave_get_num_variables(ex, infos[s].index);
        cosim_variable_description *vars = calloc((size_t)nv, sizeof *vars);
        cosim_slave_get_variables(ex, infos[s].index, vars, (size_t)nv);
        for (int k = 0; k < nv; k++) {
            if (vars[k].type != COSIM_VARIABLE_TYPE_REAL ||
                    vars[k].causality != COSIM_VARIABLE_CAUSALITY_OUTPUT)
                continue;
            cols = realloc(cols, (n_cols + 1) * sizeof *cols);
            cols[n_cols].slave = infos[s].index;
            cols[n_cols++].vr = vars[k].reference;
            printf(" %s.%s", infos[s].name, vars[k].name);
        }
        free(vars);
    }
    printf("\n");
    for (long k = 1; k <= steps; k++) {
        if (cosim_execution_step(ex, 1) != 0) {
            printf("step %ld failed: %s\n", k, cosim_last_error_message());
            return 3;
        }
        printf("%ld", k);
        for (size_t c = 0; c < n_cols; c++) {
            double v;
            cosim_observer_slave_get_real(obs, cols[c].slave, &cols[c].vr, 1, &v);
            printf(" %a", v);
        }
        printf("\n");
    }
    cosim_execution_destroy(ex);
    free(cols);
    free(infos);
    return 0;
}
