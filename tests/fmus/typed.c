/* A small FMI 2.0 co-simulation FMU written as a third party would write it, with a
 * variable of every type (see tests/typed_fmu.py for its modelDescription.xml):
 *
 *   Real     x (output, state), u_r (input, feeds y_ft), y_ft (output = 2 u_r + x),
 *            gain (parameter), u_late (input, only moves the state)
 *   Integer  n_i (input), count (output: steps done), n_out (output = n_i + offset),
 *            offset (parameter)
 *   Boolean  b_in (input), b_out (output = b_in xor flag), flag (parameter),
 *            tick (output: count is odd)
 *   String   label (parameter), s_out (output "label#count"), s_in (input),
 *            s_echo (output = s_in)
 *   Enum     mode (input, 1..3), mode_out (output = mode), level (parameter, 1..3)
 *
 * doStep(t, h): x += h (gain u_r + u_late + n_i / 2 + flag / 4 + mode / 10
 *                       + offset / 100 + level / 1000); count += 1.
 * It checks its GUID, value references and call order and says what is wrong through
 * the logger, as FMUs from others do. Compiled with -DTYPED_GUID="...". */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"
/* the value of a true Boolean output: FMI 2.0's fmi2True is 1; a test builds it with
   another non-zero value, as some FMUs in the wild return */
#ifndef TYPED_TRUE
#define TYPED_TRUE 1
#endif

#ifndef TYPED_GUID
#define TYPED_GUID "{typed-test-fmu}"
#endif

typedef struct {
    fmi2Real x, u_r, gain, u_late;
    fmi2Integer n_i, count, offset, mode, level;
    fmi2Boolean b_in, flag;
    char label[64], s_in[64], s_out[96];
    const fmi2CallbackFunctions *cb;
    fmi2String name;
    int initialized;
} Model;

#define LOG(m, status, ...) do { char msg_[256]; snprintf(msg_, sizeof msg_, __VA_ARGS__); \
    (m)->cb->logger((m)->cb->componentEnvironment, (m)->name, status, "error", msg_); } while (0)

static void refresh(Model *m) { snprintf(m->s_out, sizeof m->s_out, "%s#%d", m->label, (int)m->count); }

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) { return fmi2OK; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean log) {
    Model *m;
    if (!cb || !cb->logger) return NULL;
    if (type != fmi2CoSimulation || !guid || strcmp(guid, TYPED_GUID) != 0) {
        cb->logger(cb->componentEnvironment, name, fmi2Error, "error",
                   "fmi2Instantiate: wrong GUID or not co-simulation");
        return NULL;
    }
    m = (Model *)calloc(1, sizeof(Model));
    m->cb = cb; m->name = name; m->gain = 1.0; m->mode = 1; m->level = 1;
    strcpy(m->label, "L");
    refresh(m);
    return m;
}
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol, fmi2Real t, fmi2Real t0, fmi2Boolean s, fmi2Real t1) { return fmi2OK; }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { ((Model *)c)->initialized = 1; return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { return fmi2OK; }

#define BAD(vr) do { LOG(m, fmi2Error, "%s: no variable with value reference %u", __func__, (unsigned)(vr)); return fmi2Error; } while (0)

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Model *m = (Model *)c; size_t k;
    for (k = 0; k < n; k++) switch (vr[k]) {
        case 0: v[k] = m->x; break;
        case 1: v[k] = m->u_r; break;
        case 2: v[k] = 2.0 * m->u_r + m->x; break;
        case 3: v[k] = m->gain; break;
        case 4: v[k] = m->u_late; break;
        default: BAD(vr[k]);
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Model *m = (Model *)c; size_t k;
    for (k = 0; k < n; k++) switch (vr[k]) {
        case 1: m->u_r = v[k]; break;
        case 3: m->gain = v[k]; break;
        case 4: m->u_late = v[k]; break;
        default: BAD(vr[k]);
    }
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    Model *m = (Model *)c; size_t k;
    for (k = 0; k < n; k++) switch (vr[k]) {
        case 0: v[k] = m->n_i; break;
        case 1: v[k] = m->count; break;
        case 2: v[k] = m->n_i + m->offset; break;
        case 3: v[k] = m->offset; break;
        case 4: v[k] = m->mode; break;
        case 5: v[k] = m->mode; break;
        case 6: v[k] = m->level; break;
        default: BAD(vr[k]);
    }
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    Model *m = (Model *)c; size_t k;
    for (k = 0; k < n; k++) switch (vr[k]) {
        case 0: m->n_i = v[k]; break;
        case 3: m->offset = v[k]; break;
        case 4: if (v[k] < 1 || v[k] > 3) { LOG(m, fmi2Error, "mode = %d is not 1, 2 or 3", (int)v[k]); return fmi2Error; }
                m->mode = v[k]; break;
        case 6: m->level = v[k]; break;
        default: BAD(vr[k]);
    }
    return fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    Model *m = (Model *)c; size_t k;
    for (k = 0; k < n; k++) switch (vr[k]) {
        case 0: v[k] = m->b_in; break;
        case 1: v[k] = ((m->b_in != 0) != (m->flag != 0)) ? TYPED_TRUE : 0; break;
        case 2: v[k] = m->flag; break;
        case 3: v[k] = ((m->count % 2) == 1) ? TYPED_TRUE : 0; break;
        default: BAD(vr[k]);
    }
    return fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    Model *m = (Model *)c; size_t k;
    for (k = 0; k < n; k++) switch (vr[k]) {
        case 0: m->b_in = v[k]; break;
        case 2: m->flag = v[k]; break;
        default: BAD(vr[k]);
    }
    return fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    Model *m = (Model *)c; size_t k;
    for (k = 0; k < n; k++) switch (vr[k]) {
        case 0: v[k] = m->label; break;
        case 1: v[k] = m->s_out; break;
        case 2: case 3: v[k] = m->s_in; break;
        default: BAD(vr[k]);
    }
    return fmi2OK;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    Model *m = (Model *)c; size_t k;
    for (k = 0; k < n; k++) switch (vr[k]) {
        case 0: snprintf(m->label, sizeof m->label, "%s", v[k]); refresh(m); break;
        case 2: snprintf(m->s_in, sizeof m->s_in, "%s", v[k]); break;
        default: BAD(vr[k]);
    }
    return fmi2OK;
}
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSet) {
    Model *m = (Model *)c;
    if (!m->initialized) { LOG(m, fmi2Error, "fmi2DoStep before initialization"); return fmi2Error; }
    m->x += h * (m->gain * m->u_r + m->u_late + 0.5 * m->n_i + (m->flag ? 0.25 : 0.0)
                 + 0.1 * m->mode + 0.01 * m->offset + 0.001 * m->level);
    m->count += 1;
    refresh(m);
    return fmi2OK;
}

/* the rest of the FMI 2.0 API: not supported, as many FMUs do */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { return fmi2Error; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) { return fmi2Error; }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) { return fmi2Error; }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference a[], size_t na, const fmi2ValueReference b[], size_t nb, const fmi2Real dv[], fmi2Real dz[]) { return fmi2Error; }
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], const fmi2Real v[]) { return fmi2Error; }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], fmi2Real v[]) { return fmi2Error; }
fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) { return fmi2Error; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) { return fmi2Error; }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) { return fmi2Error; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) { return fmi2Error; }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) { return fmi2Error; }
