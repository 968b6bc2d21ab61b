/* smartbeam standalone FMUs: the FMI 3.0 layer (Co-Simulation and Model Exchange) over the core.
 *
 * The same core, model files and generated tables as the FMI 2.0 layer; FMI 3.0's own types: Float64
 * for the reals, Int32 for integers, Enumeration (accessed as Int64) for the choices, Boolean. The
 * independent variable `time` has the value reference NV (after every other variable). What this model
 * has no use for (clocks, scheduled execution, configuration mode, other integer widths, strings,
 * binaries, directional derivatives, event mode in Co-Simulation) is refused with fmi3Error and a
 * logged reason; calls with no variables succeed. */
#include <stdio.h>
#include <string.h>

#include "fmi3Functions.h"
#include "model.h"

#define VR_TIME NV

typedef struct {
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
} Host;

static void log_to_host(void *env, const char *instance, SbStatus status, const char *category,
                        const char *message) {
    const Host *h = (const Host *)env;
    (void)instance; /* FMI 3.0's logger does not take the instance name */
    if (h != NULL && h->log != NULL) h->log(h->env, (fmi3Status)status, category, message);
}

#define IN(c) ((Instance *)(c))

static fmi3Status not_provided(fmi3Instance instance, const char *what);

static fmi3Instance instantiate(fmi3String name, int interface, fmi3String token, fmi3Boolean loggingOn,
                                fmi3InstanceEnvironment env, fmi3LogMessageCallback log, const char *call) {
    Host host, *copy;
    Instance *in;
    host.env = env;
    host.log = log;
    /* FMI 3.0 has no memory callbacks: the core's defaults (calloc, free) */
    in = sb_instantiate(name, interface, token, log_to_host, &host, NULL, NULL, loggingOn, 0, call);
    if (in == NULL) return NULL;
    copy = (Host *)in->allocate(1, sizeof(Host));
    if (copy == NULL) {
        sb_log(in, SB_ERROR, "logStatusError", "%s: out of memory", call);
        sb_free_instance(in);
        return NULL;
    }
    *copy = host;
    in->env = copy;
    return in;
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    (void)nCategories;
    (void)categories;
    if (instance == NULL) return fmi3Error;
    sb_set_debug_logging(IN(instance), loggingOn);
    return fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)resourcePath; /* everything this FMU needs is compiled in */
    (void)visible;
    return instantiate(instanceName, SB_MODEL_EXCHANGE, instantiationToken, loggingOn, instanceEnvironment,
                       logMessage, "fmi3InstantiateModelExchange");
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)resourcePath;
    (void)visible;
    (void)earlyReturnAllowed; /* it never returns early */
    (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    if (eventModeUsed) { /* FMI 3.0: only for an FMU with hasEventMode = true, which this one is not */
        if (logMessage != NULL)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError", "fmi3InstantiateCoSimulation: "
                       "eventModeUsed = true, but this FMU has no event mode (hasEventMode = false)");
        return NULL;
    }
    return instantiate(instanceName, SB_COSIMULATION, instantiationToken, loggingOn, instanceEnvironment, logMessage,
                       "fmi3InstantiateCoSimulation");
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage != NULL)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError", "fmi3InstantiateScheduledExecution: this FMU "
                   "implements Co-Simulation and Model Exchange only");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) {
    Instance *in = IN(instance);
    if (in == NULL) return;
    in->release(in->env);
    sb_free_instance(in);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (sb_setup(IN(instance), startTime, "fmi3EnterInitializationMode")) return fmi3Error;
    return (fmi3Status)sb_enter_initialization(IN(instance), "fmi3EnterInitializationMode");
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    return (fmi3Status)sb_exit_initialization(IN(instance), "fmi3ExitInitializationMode");
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    if (instance != NULL && IN(instance)->st.interface == SB_COSIMULATION)
        return (fmi3Status)sb_refuse(IN(instance), SB_ERROR, "fmi3EnterEventMode: this Co-Simulation FMU has no "
                                     "event mode (hasEventMode = false)");
    return (fmi3Status)sb_enter_event_mode(IN(instance), "fmi3EnterEventMode");
}

fmi3Status fmi3Terminate(fmi3Instance instance) { return (fmi3Status)sb_terminate(IN(instance), "fmi3Terminate"); }

fmi3Status fmi3Reset(fmi3Instance instance) {
    if (instance == NULL) return fmi3Error;
    sb_reset(IN(instance));
    return fmi3OK;
}

/* --- values -------------------------------------------------------------------------------------- */

static fmi3Status counts(Instance *in, size_t nvr, size_t nValues, const char *call) {
    if (in == NULL) return fmi3Error;
    if (nValues != nvr) {
        sb_log(in, SB_ERROR, "logStatusError", "%s: nValues = %lu, but %lu scalar variables were asked for (this FMU "
               "has no %s)", call, (unsigned long)nValues, (unsigned long)nvr,
#ifdef HAS_ARRAYS
               "arrays of this type"
#else
               "arrays"
#endif
               );
        return fmi3Error;
    }
    return fmi3OK;
}

#ifdef HAS_ARRAYS
/* Float64 with arrays (several pairs): an array's value reference is its first element's scalar index and
 * stands for VAR_SIZE of them; 0 and the number of scalars, or -1 (logged) for a reference that is no
 * variable's or a count that does not match */
static long scalars(Instance *in, const fmi3ValueReference vr[], size_t nvr, size_t nValues, const char *call) {
    size_t i, total = 0;
    if (in == NULL) return -1;
    if (nvr > 0 && vr == NULL) {
        sb_refuse(in, SB_ERROR, "a NULL array was passed");
        return -1;
    }
    for (i = 0; i < nvr; i++) {
        if (vr[i] == VR_TIME) { total += 1; continue; }
        if (vr[i] >= NV || VAR_SIZE[vr[i]] == 0) {
            sb_log(in, SB_ERROR, "logStatusError", "%s: value reference %u is no variable of this FMU (an array's is "
                   "its first element's)", call, (unsigned)vr[i]);
            return -1;
        }
        total += (size_t)VAR_SIZE[vr[i]];
    }
    if (total != nValues) {
        sb_log(in, SB_ERROR, "logStatusError", "%s: nValues = %lu, but the %lu variables asked for have %lu values",
               call, (unsigned long)nValues, (unsigned long)nvr, (unsigned long)total);
        return -1;
    }
    return (long)total;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues) {
    size_t i, pos = 0;
    int j;
    if (scalars(IN(instance), vr, nvr, nValues, "fmi3GetFloat64") < 0) return fmi3Error;
    if (nvr > 0 && values == NULL)
        return (fmi3Status)sb_refuse(IN(instance), SB_ERROR, "fmi3GetFloat64: a NULL array was passed");
    for (i = 0; i < nvr; i++) {
        if (vr[i] == VR_TIME) continue;
        for (j = 0; j < VAR_SIZE[vr[i]]; j++) {
            unsigned int s = vr[i] + (unsigned int)j;
            if (sb_begin_get(IN(instance), &s, 1, values, 'R', "fmi3GetFloat64")) return fmi3Error;
        }
    }
    for (i = 0; i < nvr; i++) {
        if (vr[i] == VR_TIME) {
            values[pos++] = IN(instance)->st.time;
            continue;
        }
        for (j = 0; j < VAR_SIZE[vr[i]]; j++) values[pos++] = IN(instance)->st.v[vr[i] + (unsigned int)j];
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues) {
    size_t i, pos = 0;
    int j;
    SbStatus worst = SB_OK;
    if (scalars(IN(instance), vr, nvr, nValues, "fmi3SetFloat64") < 0) return fmi3Error;
    if (nvr > 0 && values == NULL)
        return (fmi3Status)sb_refuse(IN(instance), SB_ERROR, "fmi3SetFloat64: a NULL array was passed");
    for (i = 0; i < nvr; i++)
        if (vr[i] == VR_TIME)
            return (fmi3Status)sb_refuse(IN(instance), SB_ERROR, "fmi3SetFloat64: time is the independent variable "
                                         "(set it with fmi3SetTime or a step)");
    { /* the elements as one call of scalars (a model checks the call's values together where it must) */
        unsigned int local[64], *scalar = local;
        if (nValues > 64) {
            scalar = (unsigned int *)IN(instance)->allocate(nValues, sizeof(unsigned int));
            if (scalar == NULL) return (fmi3Status)sb_refuse(IN(instance), SB_ERROR, "fmi3SetFloat64: out of memory");
        }
        for (i = 0; i < nvr; i++)
            for (j = 0; j < VAR_SIZE[vr[i]]; j++) scalar[pos++] = vr[i] + (unsigned int)j;
        worst = sb_set_values(IN(instance), scalar, nValues, values, 'R', "fmi3SetFloat64");
        if (scalar != local) IN(instance)->release(scalar);
    }
    return (fmi3Status)worst;
}
#else
fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues) {
    size_t i;
    if (counts(IN(instance), nvr, nValues, "fmi3GetFloat64")) return fmi3Error;
    if (nvr > 0 && (vr == NULL || values == NULL))
        return (fmi3Status)sb_refuse(IN(instance), SB_ERROR, "fmi3GetFloat64: a NULL array was passed");
    for (i = 0; i < nvr; i++) { /* `time` is no model variable of the core */
        if (vr[i] != VR_TIME && sb_begin_get(IN(instance), vr + i, 1, values, 'R', "fmi3GetFloat64"))
            return fmi3Error;
    }
    for (i = 0; i < nvr; i++) values[i] = vr[i] == VR_TIME ? IN(instance)->st.time : IN(instance)->st.v[vr[i]];
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues) {
    size_t i;
    if (counts(IN(instance), nvr, nValues, "fmi3SetFloat64")) return fmi3Error;
    for (i = 0; vr != NULL && i < nvr; i++)
        if (vr[i] == VR_TIME)
            return (fmi3Status)sb_refuse(IN(instance), SB_ERROR, "fmi3SetFloat64: time is the independent variable "
                                         "(set it with fmi3SetTime or a step)");
    return (fmi3Status)sb_set_values(IN(instance), vr, nvr, values, 'R', "fmi3SetFloat64");
}
#endif

static fmi3Status get_ints(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, void *values,
                           size_t nValues, char type, const char *call) {
    size_t i;
    if (counts(IN(instance), nvr, nValues, call) || sb_begin_get(IN(instance), vr, nvr, values, type, call))
        return fmi3Error;
    for (i = 0; i < nvr; i++) {
        double v = IN(instance)->st.v[vr[i]];
        if (type == 'J') ((fmi3Int32 *)values)[i] = (fmi3Int32)v;
        else if (type == 'E') ((fmi3Int64 *)values)[i] = (fmi3Int64)v;
        else ((fmi3Boolean *)values)[i] = v != 0.0;
    }
    return fmi3OK;
}

/* integers and Booleans go to the core as doubles, in chunks (no allocation) */
static fmi3Status set_ints(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const void *values,
                           size_t nValues, char type, const char *call) {
    double buf[64];
    size_t i, done = 0;
    SbStatus status = SB_OK, r;
    if (counts(IN(instance), nvr, nValues, call)) return fmi3Error;
    if (nvr == 0 || vr == NULL || values == NULL) return (fmi3Status)sb_set_values(IN(instance), vr, nvr, NULL, type, call);
    while (done < nvr) {
        size_t k = nvr - done < 64 ? nvr - done : 64;
        for (i = 0; i < k; i++) {
            size_t j = done + i;
            buf[i] = type == 'J' ? (double)((const fmi3Int32 *)values)[j]
                     : type == 'E' ? (double)((const fmi3Int64 *)values)[j]
                     : (((const fmi3Boolean *)values)[j] ? 1.0 : 0.0);
        }
        r = sb_set_values(IN(instance), vr + done, k, buf, type, call);
        if (r > status) status = r;
        done += k;
    }
    return (fmi3Status)status;
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 values[],
                        size_t nValues) {
    return get_ints(instance, vr, nvr, values, nValues, 'J', "fmi3GetInt32");
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 values[],
                        size_t nValues) {
    return set_ints(instance, vr, nvr, values, nValues, 'J', "fmi3SetInt32");
}

fmi3Status fmi3GetInt64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Int64 values[],
                        size_t nValues) {
    return get_ints(instance, vr, nvr, values, nValues, 'E', "fmi3GetInt64");
}

fmi3Status fmi3SetInt64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Int64 values[],
                        size_t nValues) {
    return set_ints(instance, vr, nvr, values, nValues, 'E', "fmi3SetInt64");
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Boolean values[],
                          size_t nValues) {
    return get_ints(instance, vr, nvr, values, nValues, 'B', "fmi3GetBoolean");
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Boolean values[], size_t nValues) {
    return set_ints(instance, vr, nvr, values, nValues, 'B', "fmi3SetBoolean");
}

/* the types this FMU has no variable of: fmi3OK for no variables, else fmi3Error (logged) */
static fmi3Status none_of(fmi3Instance instance, size_t nvr, const char *call) {
    char msg[160];
    if (instance == NULL) return fmi3Error;
    if (nvr == 0) return fmi3OK;
    snprintf(msg, sizeof msg, "%s: this FMU has no variable of this type", call);
    return (fmi3Status)sb_refuse(IN(instance), SB_ERROR, msg);
}

#define NO_VARIABLES(NAME, TYPE)                                                                                 \
    fmi3Status fmi3Get##NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, TYPE values[],   \
                             size_t nValues) {                                                                   \
        (void)vr; (void)values; (void)nValues;                                                                   \
        return none_of(instance, nvr, "fmi3Get" #NAME);                                                          \
    }                                                                                                            \
    fmi3Status fmi3Set##NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,                  \
                             const TYPE values[], size_t nValues) {                                              \
        (void)vr; (void)values; (void)nValues;                                                                   \
        return none_of(instance, nvr, "fmi3Set" #NAME);                                                          \
    }

NO_VARIABLES(Float32, fmi3Float32)
NO_VARIABLES(Int8, fmi3Int8)
NO_VARIABLES(UInt8, fmi3UInt8)
NO_VARIABLES(Int16, fmi3Int16)
NO_VARIABLES(UInt16, fmi3UInt16)
NO_VARIABLES(UInt32, fmi3UInt32)
NO_VARIABLES(UInt64, fmi3UInt64)
NO_VARIABLES(String, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues) {
    (void)vr; (void)valueSizes; (void)values; (void)nValues;
    return none_of(instance, nvr, "fmi3GetBinary");
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues) {
    (void)vr; (void)valueSizes; (void)values; (void)nValues;
    return none_of(instance, nvr, "fmi3SetBinary");
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    (void)vr; (void)values;
    return none_of(instance, nvr, "fmi3GetClock");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[]) {
    (void)vr; (void)values;
    return none_of(instance, nvr, "fmi3SetClock");
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference vr, size_t *n) {
    (void)vr; (void)n;
    if (instance == NULL) return fmi3Error;
    return (fmi3Status)sb_refuse(IN(instance), SB_ERROR, "fmi3GetNumberOfVariableDependencies: not provided (the "
                                 "model description lists every dependency)");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents;
    (void)dependencyKinds; (void)nDependencies;
    if (instance == NULL) return fmi3Error;
    return (fmi3Status)sb_refuse(IN(instance), SB_ERROR, "fmi3GetVariableDependencies: not provided (the model "
                                 "description lists every dependency)");
}

/* --- FMU states ------------------------------------------------------------------------------------ */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    return (fmi3Status)sb_get_state(IN(instance), FMUState, "fmi3GetFMUState");
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    return (fmi3Status)sb_set_state(IN(instance), FMUState, "fmi3SetFMUState");
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    return (fmi3Status)sb_free_state(IN(instance), FMUState, "fmi3FreeFMUState");
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    return (fmi3Status)sb_serialized_size(IN(instance), FMUState, size, "fmi3SerializedFMUStateSize");
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size) {
    return (fmi3Status)sb_serialize(IN(instance), FMUState, (unsigned char *)serializedState, size,
                                    "fmi3SerializeFMUState");
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    return (fmi3Status)sb_deserialize(IN(instance), (const unsigned char *)serializedState, size, FMUState,
                                      "fmi3DeserializeFMUState");
}

/* --- what this FMU does not provide ----------------------------------------------------------------- */

static fmi3Status not_provided(fmi3Instance instance, const char *what) {
    char msg[256];
    if (instance == NULL) return fmi3Error;
    snprintf(msg, sizeof msg, "%s is not provided by this FMU", what);
    return (fmi3Status)sb_refuse(IN(instance), SB_ERROR, msg);
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    if (instance == NULL) return fmi3Error;
#ifdef HAS_ARRAYS
    (void)unknowns; (void)knowns; (void)seed; (void)sensitivity; (void)nSeed; (void)nSensitivity;
    return not_provided(instance, "fmi3GetDirectionalDerivative (providesDirectionalDerivatives = false: an FMU "
                        "of several pairs has arrays)");
#endif
    if (nSeed != nKnowns || nSensitivity != nUnknowns)
        return (fmi3Status)sb_refuse(IN(instance), SB_ERROR, "fmi3GetDirectionalDerivative: nSeed and nSensitivity "
                                     "must equal nKnowns and nUnknowns (this FMU has no arrays)");
    return (fmi3Status)sb_directional_derivative(IN(instance), unknowns, nUnknowns, knowns, nKnowns, seed,
                                                 sensitivity, "fmi3GetDirectionalDerivative");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    return not_provided(instance, "fmi3GetAdjointDerivative (providesAdjointDerivatives = false)");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    return not_provided(instance, "fmi3EnterConfigurationMode (no structural parameters)");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    return not_provided(instance, "fmi3ExitConfigurationMode (no structural parameters)");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    (void)vr; (void)intervals; (void)qualifiers;
    return none_of(instance, nvr, "fmi3GetIntervalDecimal");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    (void)vr; (void)counters; (void)resolutions; (void)qualifiers;
    return none_of(instance, nvr, "fmi3GetIntervalFraction");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               fmi3Float64 shifts[]) {
    (void)vr; (void)shifts;
    return none_of(instance, nvr, "fmi3GetShiftDecimal");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)vr; (void)counters; (void)resolutions;
    return none_of(instance, nvr, "fmi3GetShiftFraction");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[]) {
    (void)vr; (void)intervals;
    return none_of(instance, nvr, "fmi3SetIntervalDecimal");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr; (void)counters; (void)resolutions;
    return none_of(instance, nvr, "fmi3SetIntervalFraction");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[]) {
    (void)vr; (void)shifts;
    return none_of(instance, nvr, "fmi3SetShiftDecimal");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr; (void)counters; (void)resolutions;
    return none_of(instance, nvr, "fmi3SetShiftFraction");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    /* no clocked partitions: the discrete states change at time events only (fmi3UpdateDiscreteStates) */
    return instance == NULL ? fmi3Error : fmi3OK;
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference; (void)activationTime;
    return not_provided(instance, "fmi3ActivateModelPartition (Scheduled Execution)");
}

/* --- Model Exchange ------------------------------------------------------------------------------------ */

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    int more, terminate, defined;
    double next;
    SbStatus s;
    if (instance == NULL) return fmi3Error;
    if (!discreteStatesNeedUpdate || !terminateSimulation || !nominalsOfContinuousStatesChanged
        || !valuesOfContinuousStatesChanged || !nextEventTimeDefined || !nextEventTime)
        return (fmi3Status)sb_refuse(IN(instance), SB_ERROR, "fmi3UpdateDiscreteStates: NULL argument");
    s = sb_update_discrete_states(IN(instance), &more, &terminate, &defined, &next, "fmi3UpdateDiscreteStates");
    if (s != SB_OK) return (fmi3Status)s;
    *discreteStatesNeedUpdate = more != 0;
    *terminateSimulation = terminate != 0;
    *nominalsOfContinuousStatesChanged = 0;
    *valuesOfContinuousStatesChanged = 0;
    *nextEventTimeDefined = defined != 0;
    *nextEventTime = next;
    return fmi3OK;
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    return (fmi3Status)sb_enter_continuous_mode(IN(instance), "fmi3EnterContinuousTimeMode");
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    int event, terminate;
    SbStatus s;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (instance == NULL) return fmi3Error;
    if (enterEventMode == NULL || terminateSimulation == NULL)
        return (fmi3Status)sb_refuse(IN(instance), SB_ERROR, "fmi3CompletedIntegratorStep: NULL argument");
    s = sb_completed_integrator_step(IN(instance), &event, &terminate, "fmi3CompletedIntegratorStep");
    if (s != SB_OK) return (fmi3Status)s;
    *enterEventMode = event != 0;
    *terminateSimulation = terminate != 0;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    return (fmi3Status)sb_set_time(IN(instance), time, "fmi3SetTime");
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    return (fmi3Status)sb_set_x(IN(instance), continuousStates, nContinuousStates, "fmi3SetContinuousStates");
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
    return (fmi3Status)sb_get_derivatives(IN(instance), derivatives, nContinuousStates,
                                          "fmi3GetContinuousStateDerivatives");
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators) {
    (void)eventIndicators;
    if (instance == NULL) return fmi3Error;
    if (nEventIndicators == 0) return fmi3OK;
    return (fmi3Status)sb_refuse(IN(instance), SB_ERROR, "fmi3GetEventIndicators: this FMU has no event indicators "
                                 "(its events are time events)");
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates) {
    return (fmi3Status)sb_get_x(IN(instance), continuousStates, nContinuousStates, "fmi3GetContinuousStates");
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates) {
    return (fmi3Status)sb_get_nominals(IN(instance), nominals, nContinuousStates, "fmi3GetNominalsOfContinuousStates");
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    if (instance == NULL || nEventIndicators == NULL) return fmi3Error;
    *nEventIndicators = 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    if (instance == NULL || nContinuousStates == NULL) return fmi3Error;
    *nContinuousStates = (size_t)NX;
    return fmi3OK;
}

/* --- Co-Simulation ------------------------------------------------------------------------------------ */

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    return not_provided(instance, "fmi3EnterStepMode (hasEventMode = false: the FMU is in step mode after "
                        "initialization)");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues) {
    (void)vr; (void)nvr; (void)orders; (void)values; (void)nValues;
    return not_provided(instance, "fmi3GetOutputDerivatives (maxOutputDerivativeOrder = 0)");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime) {
    SbStatus s;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (instance == NULL) return fmi3Error;
    if (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime)
        return (fmi3Status)sb_refuse(IN(instance), SB_ERROR, "fmi3DoStep: NULL argument");
    s = sb_do_step(IN(instance), currentCommunicationPoint, communicationStepSize, "fmi3DoStep");
    *eventHandlingNeeded = 0;
    *terminateSimulation = 0;
    *earlyReturn = 0;
    *lastSuccessfulTime = IN(instance)->last_successful_time;
    return (fmi3Status)s;
}
