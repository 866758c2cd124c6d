/* The FMI 3.0 functions of formation-cosim's Python loader (loader.h): each forwards
   to pythonfmu3's bridge, which the fmi3Instantiate* functions load first, with Python
   when the host has none. Compiled by fmus/build.py with fmpy's copy of the FMI 3.0
   headers, so every signature here is checked against the standard's. */
#include "fmi3Functions.h"
#include "loader.h"

#include <stdio.h>

/* X(return type, name, (parameters), (arguments)) of every function forwarded as is */
#define FORWARDED(X) \
    X(fmi3Status, fmi3ActivateModelPartition, (fmi3Instance instance, fmi3ValueReference clockReference, fmi3Float64 activationTime), (instance, clockReference, activationTime)) \
    X(fmi3Status, fmi3CompletedIntegratorStep, (fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean* enterEventMode, fmi3Boolean* terminateSimulation), (instance, noSetFMUStatePriorToCurrentPoint, enterEventMode, terminateSimulation)) \
    X(fmi3Status, fmi3DeserializeFMUState, (fmi3Instance instance, const fmi3Byte serializedState[], size_t size, fmi3FMUState* FMUState), (instance, serializedState, size, FMUState)) \
    X(fmi3Status, fmi3DoStep, (fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean* eventHandlingNeeded, fmi3Boolean* terminateSimulation, fmi3Boolean* earlyReturn, fmi3Float64* lastSuccessfulTime), (instance, currentCommunicationPoint, communicationStepSize, noSetFMUStatePriorToCurrentPoint, eventHandlingNeeded, terminateSimulation, earlyReturn, lastSuccessfulTime)) \
    X(fmi3Status, fmi3EnterConfigurationMode, (fmi3Instance instance), (instance)) \
    X(fmi3Status, fmi3EnterContinuousTimeMode, (fmi3Instance instance), (instance)) \
    X(fmi3Status, fmi3EnterEventMode, (fmi3Instance instance), (instance)) \
    X(fmi3Status, fmi3EnterInitializationMode, (fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance, fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime), (instance, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime)) \
    X(fmi3Status, fmi3EnterStepMode, (fmi3Instance instance), (instance)) \
    X(fmi3Status, fmi3EvaluateDiscreteStates, (fmi3Instance instance), (instance)) \
    X(fmi3Status, fmi3ExitConfigurationMode, (fmi3Instance instance), (instance)) \
    X(fmi3Status, fmi3ExitInitializationMode, (fmi3Instance instance), (instance)) \
    X(fmi3Status, fmi3FreeFMUState, (fmi3Instance instance, fmi3FMUState* FMUState), (instance, FMUState)) \
    X(fmi3Status, fmi3GetAdjointDerivative, (fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity), (instance, unknowns, nUnknowns, knowns, nKnowns, seed, nSeed, sensitivity, nSensitivity)) \
    X(fmi3Status, fmi3GetBinary, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, size_t valueSizes[], fmi3Binary values[], size_t nValues), (instance, valueReferences, nValueReferences, valueSizes, values, nValues)) \
    X(fmi3Status, fmi3GetBoolean, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Boolean values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3Status, fmi3GetClock, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Clock values[]), (instance, valueReferences, nValueReferences, values)) \
    X(fmi3Status, fmi3GetContinuousStateDerivatives, (fmi3Instance instance, fmi3Float64 derivatives[], size_t nContinuousStates), (instance, derivatives, nContinuousStates)) \
    X(fmi3Status, fmi3GetContinuousStates, (fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates), (instance, continuousStates, nContinuousStates)) \
    X(fmi3Status, fmi3GetDirectionalDerivative, (fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity), (instance, unknowns, nUnknowns, knowns, nKnowns, seed, nSeed, sensitivity, nSensitivity)) \
    X(fmi3Status, fmi3GetEventIndicators, (fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators), (instance, eventIndicators, nEventIndicators)) \
    X(fmi3Status, fmi3GetFMUState, (fmi3Instance instance, fmi3FMUState* FMUState), (instance, FMUState)) \
    X(fmi3Status, fmi3GetFloat32, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Float32 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3Status, fmi3GetFloat64, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Float64 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3Status, fmi3GetInt16, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Int16 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3Status, fmi3GetInt32, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Int32 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3Status, fmi3GetInt64, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Int64 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3Status, fmi3GetInt8, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Int8 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3Status, fmi3GetIntervalDecimal, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]), (instance, valueReferences, nValueReferences, intervals, qualifiers)) \
    X(fmi3Status, fmi3GetIntervalFraction, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[]), (instance, valueReferences, nValueReferences, counters, resolutions, qualifiers)) \
    X(fmi3Status, fmi3GetNominalsOfContinuousStates, (fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates), (instance, nominals, nContinuousStates)) \
    X(fmi3Status, fmi3GetNumberOfContinuousStates, (fmi3Instance instance, size_t* nContinuousStates), (instance, nContinuousStates)) \
    X(fmi3Status, fmi3GetNumberOfEventIndicators, (fmi3Instance instance, size_t* nEventIndicators), (instance, nEventIndicators)) \
    X(fmi3Status, fmi3GetNumberOfVariableDependencies, (fmi3Instance instance, fmi3ValueReference valueReference, size_t* nDependencies), (instance, valueReference, nDependencies)) \
    X(fmi3Status, fmi3GetOutputDerivatives, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues), (instance, valueReferences, nValueReferences, orders, values, nValues)) \
    X(fmi3Status, fmi3GetShiftDecimal, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Float64 shifts[]), (instance, valueReferences, nValueReferences, shifts)) \
    X(fmi3Status, fmi3GetShiftFraction, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[]), (instance, valueReferences, nValueReferences, counters, resolutions)) \
    X(fmi3Status, fmi3GetString, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3String values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3Status, fmi3GetUInt16, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt16 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3Status, fmi3GetUInt32, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt32 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3Status, fmi3GetUInt64, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt64 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3Status, fmi3GetUInt8, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt8 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3Status, fmi3GetVariableDependencies, (fmi3Instance instance, fmi3ValueReference dependent, size_t elementIndicesOfDependent[], fmi3ValueReference independents[], size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[], size_t nDependencies), (instance, dependent, elementIndicesOfDependent, independents, elementIndicesOfIndependents, dependencyKinds, nDependencies)) \
    X(fmi3Status, fmi3Reset, (fmi3Instance instance), (instance)) \
    X(fmi3Status, fmi3SerializeFMUState, (fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size), (instance, FMUState, serializedState, size)) \
    X(fmi3Status, fmi3SerializedFMUStateSize, (fmi3Instance instance, fmi3FMUState FMUState, size_t* size), (instance, FMUState, size)) \
    X(fmi3Status, fmi3SetBinary, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const size_t valueSizes[], const fmi3Binary values[], size_t nValues), (instance, valueReferences, nValueReferences, valueSizes, values, nValues)) \
    X(fmi3Status, fmi3SetBoolean, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Boolean values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3Status, fmi3SetClock, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Clock values[]), (instance, valueReferences, nValueReferences, values)) \
    X(fmi3Status, fmi3SetContinuousStates, (fmi3Instance instance, const fmi3Float64 continuousStates[], size_t nContinuousStates), (instance, continuousStates, nContinuousStates)) \
    X(fmi3Status, fmi3SetDebugLogging, (fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories, const fmi3String categories[]), (instance, loggingOn, nCategories, categories)) \
    X(fmi3Status, fmi3SetFMUState, (fmi3Instance instance, fmi3FMUState FMUState), (instance, FMUState)) \
    X(fmi3Status, fmi3SetFloat32, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Float32 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3Status, fmi3SetFloat64, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Float64 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3Status, fmi3SetInt16, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Int16 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3Status, fmi3SetInt32, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Int32 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3Status, fmi3SetInt64, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Int64 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3Status, fmi3SetInt8, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Int8 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3Status, fmi3SetIntervalDecimal, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Float64 intervals[]), (instance, valueReferences, nValueReferences, intervals)) \
    X(fmi3Status, fmi3SetIntervalFraction, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]), (instance, valueReferences, nValueReferences, counters, resolutions)) \
    X(fmi3Status, fmi3SetShiftDecimal, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Float64 shifts[]), (instance, valueReferences, nValueReferences, shifts)) \
    X(fmi3Status, fmi3SetShiftFraction, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]), (instance, valueReferences, nValueReferences, counters, resolutions)) \
    X(fmi3Status, fmi3SetString, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3String values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3Status, fmi3SetTime, (fmi3Instance instance, fmi3Float64 time), (instance, time)) \
    X(fmi3Status, fmi3SetUInt16, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt16 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3Status, fmi3SetUInt32, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt32 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3Status, fmi3SetUInt64, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt64 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3Status, fmi3SetUInt8, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt8 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3Status, fmi3Terminate, (fmi3Instance instance), (instance)) \
    X(fmi3Status, fmi3UpdateDiscreteStates, (fmi3Instance instance, fmi3Boolean* discreteStatesNeedUpdate, fmi3Boolean* terminateSimulation, fmi3Boolean* nominalsOfContinuousStatesChanged, fmi3Boolean* valuesOfContinuousStatesChanged, fmi3Boolean* nextEventTimeDefined, fmi3Float64* nextEventTime), (instance, discreteStatesNeedUpdate, terminateSimulation, nominalsOfContinuousStatesChanged, valuesOfContinuousStatesChanged, nextEventTimeDefined, nextEventTime))

#define INDEX(ret, name, params, args) I_##name,
enum { FORWARDED(INDEX) I_fmi3GetVersion, I_fmi3InstantiateCoSimulation,
       I_fmi3InstantiateModelExchange, I_fmi3InstantiateScheduledExecution,
       I_fmi3FreeInstance, N_FUNCTIONS };
#define NAME(ret, name, params, args) #name,
static const char *const names[N_FUNCTIONS] = {
    FORWARDED(NAME) "fmi3GetVersion", "fmi3InstantiateCoSimulation",
    "fmi3InstantiateModelExchange", "fmi3InstantiateScheduledExecution", "fmi3FreeInstance"
};
static void *table[N_FUNCTIONS];

#define DEFINE(ret, name, params, args) \
    ret name params { return ((name##TYPE *)table[I_##name]) args; }
FORWARDED(DEFINE)

/* the one function a host may call before any instance: the bridge's answer once it is
   loaded, the standard's (the same) before */
const char *fmi3GetVersion(void)
{
    return fcosim_loaded() ? ((fmi3GetVersionTYPE *)table[I_fmi3GetVersion])() : fmi3Version;
}

/* load the bridge (and Python) for an instance: 0 when it is loaded; else the reason
   goes to the host's logger (stderr without one) */
static int load(fmi3String instanceName, fmi3String resourcePath, fmi3Boolean loggingOn,
                fmi3InstanceEnvironment env, fmi3LogMessageCallback logMessage)
{
    char why[4096], note[2048];
    if (fcosim_load(resourcePath, names, table, N_FUNCTIONS, why, sizeof why, note,
                    sizeof note)) {
        if (logMessage) {
            logMessage(env, fmi3Error, "logStatusError", why);
        } else {
            fprintf(stderr, "%s: %s\n", instanceName ? instanceName : "fmi3Instantiate", why);
        }
        return -1;
    }
    if (*note && loggingOn && logMessage)
        logMessage(env, fmi3OK, "logStatusInfo", note);
    return 0;
}

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate)
{
    if (load(instanceName, resourcePath, loggingOn, instanceEnvironment, logMessage))
        return NULL;
    return ((fmi3InstantiateCoSimulationTYPE *)table[I_fmi3InstantiateCoSimulation])(
        instanceName, instantiationToken, resourcePath, visible, loggingOn, eventModeUsed,
        earlyReturnAllowed, requiredIntermediateVariables, nRequiredIntermediateVariables,
        instanceEnvironment, logMessage, intermediateUpdate);
}

fmi3Instance fmi3InstantiateModelExchange(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage)
{
    if (load(instanceName, resourcePath, loggingOn, instanceEnvironment, logMessage))
        return NULL;
    return ((fmi3InstantiateModelExchangeTYPE *)table[I_fmi3InstantiateModelExchange])(
        instanceName, instantiationToken, resourcePath, visible, loggingOn,
        instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption)
{
    if (load(instanceName, resourcePath, loggingOn, instanceEnvironment, logMessage))
        return NULL;
    return ((fmi3InstantiateScheduledExecutionTYPE *)
            table[I_fmi3InstantiateScheduledExecution])(
        instanceName, instantiationToken, resourcePath, visible, loggingOn,
        instanceEnvironment, logMessage, clockUpdate, lockPreemption, unlockPreemption);
}

void fmi3FreeInstance(fmi3Instance instance)
{
    ((fmi3FreeInstanceTYPE *)table[I_fmi3FreeInstance])(instance);
}
