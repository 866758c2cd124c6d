/* The FMI 2.0 functions of formation-cosim's Python loader (loader.h): each forwards
   to pythonfmu's bridge, which fmi2Instantiate loads first, with Python when the host
   has none. Compiled by fmus/build.py with fmpy's copy of the FMI 2.0 headers, so every
   signature here is checked against the standard's. */
#include "fmi2Functions.h"
#include "loader.h"

#include <stdio.h>

/* X(return type, name, (parameters), (arguments)) of every function forwarded as is */
#define FORWARDED(X) \
    X(fmi2Status, fmi2CancelStep, (fmi2Component c), (c)) \
    X(fmi2Status, fmi2DeSerializeFMUstate, (fmi2Component c, const fmi2Byte serializedState[], size_t size, fmi2FMUstate* FMUstate), (c, serializedState, size, FMUstate)) \
    X(fmi2Status, fmi2DoStep, (fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint), (c, currentCommunicationPoint, communicationStepSize, noSetFMUStatePriorToCurrentPoint)) \
    X(fmi2Status, fmi2EnterInitializationMode, (fmi2Component c), (c)) \
    X(fmi2Status, fmi2ExitInitializationMode, (fmi2Component c), (c)) \
    X(fmi2Status, fmi2FreeFMUstate, (fmi2Component c, fmi2FMUstate* FMUstate), (c, FMUstate)) \
    X(fmi2Status, fmi2GetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]), (c, vr, nvr, value)) \
    X(fmi2Status, fmi2GetBooleanStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Boolean* value), (c, s, value)) \
    X(fmi2Status, fmi2GetDirectionalDerivative, (fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown, const fmi2ValueReference vKnown_ref[], size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[]), (c, vUnknown_ref, nUnknown, vKnown_ref, nKnown, dvKnown, dvUnknown)) \
    X(fmi2Status, fmi2GetFMUstate, (fmi2Component c, fmi2FMUstate* FMUstate), (c, FMUstate)) \
    X(fmi2Status, fmi2GetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]), (c, vr, nvr, value)) \
    X(fmi2Status, fmi2GetIntegerStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Integer* value), (c, s, value)) \
    X(fmi2Status, fmi2GetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]), (c, vr, nvr, value)) \
    X(fmi2Status, fmi2GetRealOutputDerivatives, (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer order[], fmi2Real value[]), (c, vr, nvr, order, value)) \
    X(fmi2Status, fmi2GetRealStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Real* value), (c, s, value)) \
    X(fmi2Status, fmi2GetStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Status* value), (c, s, value)) \
    X(fmi2Status, fmi2GetString, (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]), (c, vr, nvr, value)) \
    X(fmi2Status, fmi2GetStringStatus, (fmi2Component c, const fmi2StatusKind s, fmi2String* value), (c, s, value)) \
    X(fmi2Status, fmi2Reset, (fmi2Component c), (c)) \
    X(fmi2Status, fmi2SerializeFMUstate, (fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size), (c, FMUstate, serializedState, size)) \
    X(fmi2Status, fmi2SerializedFMUstateSize, (fmi2Component c, fmi2FMUstate FMUstate, size_t* size), (c, FMUstate, size)) \
    X(fmi2Status, fmi2SetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]), (c, vr, nvr, value)) \
    X(fmi2Status, fmi2SetDebugLogging, (fmi2Component c, fmi2Boolean loggingOn, size_t nCategories, const fmi2String categories[]), (c, loggingOn, nCategories, categories)) \
    X(fmi2Status, fmi2SetFMUstate, (fmi2Component c, fmi2FMUstate FMUstate), (c, FMUstate)) \
    X(fmi2Status, fmi2SetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]), (c, vr, nvr, value)) \
    X(fmi2Status, fmi2SetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]), (c, vr, nvr, value)) \
    X(fmi2Status, fmi2SetRealInputDerivatives, (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer order[], const fmi2Real value[]), (c, vr, nvr, order, value)) \
    X(fmi2Status, fmi2SetString, (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]), (c, vr, nvr, value)) \
    X(fmi2Status, fmi2SetupExperiment, (fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance, fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime), (c, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime)) \
    X(fmi2Status, fmi2Terminate, (fmi2Component c), (c))

#define INDEX(ret, name, params, args) I_##name,
enum { FORWARDED(INDEX) I_fmi2GetTypesPlatform, I_fmi2GetVersion, I_fmi2Instantiate,
       I_fmi2FreeInstance, N_FUNCTIONS };
#define NAME(ret, name, params, args) #name,
static const char *const names[N_FUNCTIONS] = {
    FORWARDED(NAME) "fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2Instantiate",
    "fmi2FreeInstance"
};
static void *table[N_FUNCTIONS];

#define DEFINE(ret, name, params, args) \
    ret name params { return ((name##TYPE *)table[I_##name]) args; }
FORWARDED(DEFINE)

/* the two functions a host may call before any instance: the bridge's answers once it
   is loaded, the standard's (the same) before */
const char *fmi2GetTypesPlatform(void)
{
    return fcosim_loaded() ? ((fmi2GetTypesPlatformTYPE *)table[I_fmi2GetTypesPlatform])()
                           : fmi2TypesPlatform;
}

const char *fmi2GetVersion(void)
{
    return fcosim_loaded() ? ((fmi2GetVersionTYPE *)table[I_fmi2GetVersion])()
                           : fmi2Version;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType,
                              fmi2String fmuGUID, fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    char why[4096], note[2048];
    if (fcosim_load(fmuResourceLocation, names, table, N_FUNCTIONS, why, sizeof why, note,
                    sizeof note)) {
        if (functions && functions->logger)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error,
                              "logStatusError", "%s", why);
        else
            fprintf(stderr, "%s: %s\n", instanceName ? instanceName : "fmi2Instantiate", why);
        return NULL;
    }
    if (*note && loggingOn && functions && functions->logger)
        functions->logger(functions->componentEnvironment, instanceName, fmi2OK,
                          "logStatusInfo", "%s", note);
    return ((fmi2InstantiateTYPE *)table[I_fmi2Instantiate])(
        instanceName, fmuType, fmuGUID, fmuResourceLocation, functions, visible, loggingOn);
}

void fmi2FreeInstance(fmi2Component c)
{
    ((fmi2FreeInstanceTYPE *)table[I_fmi2FreeInstance])(c);
}
