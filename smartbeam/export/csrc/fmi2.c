/* smartbeam standalone FMUs: the FMI 2.0 layer (Co-Simulation and Model Exchange) over the core.
 *
 * Every function checks its instance and hands the work to core.c; statuses map one to one (SbStatus has
 * fmi2Status's values). Only the fmi2 functions are exported (FMI2_Export); everything else is hidden
 * (-fvisibility=hidden, or not dllexport on Windows). */
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"
#include "model.h"

/* the host's logger gets the message as its format argument: core.c escaped every '%' */
static void log_to_host(void *env, const char *instance, SbStatus status, const char *category,
                        const char *message) {
    const fmi2CallbackFunctions *cb = (const fmi2CallbackFunctions *)env;
    if (cb != NULL && cb->logger != NULL)
        cb->logger(cb->componentEnvironment, instance, (fmi2Status)status, category, message);
}

#define IN(c) ((Instance *)(c))

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    (void)nCategories;
    (void)categories;
    if (c == NULL) return fmi2Error;
    sb_set_debug_logging(IN(c), loggingOn);
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    static const fmi2CallbackFunctions none = {NULL, NULL, NULL, NULL, NULL};
    const fmi2CallbackFunctions *cb = functions != NULL ? functions : &none;
    int interface = fmuType == fmi2CoSimulation ? SB_COSIMULATION : fmuType == fmi2ModelExchange
                    ? SB_MODEL_EXCHANGE : -1;
    Instance *in;
    (void)fmuResourceLocation; /* everything this FMU needs is compiled in */
    (void)visible;
    /* the core allocates the instance (logging through the host's callbacks meanwhile); then the instance
     * gets a copy of them, which its logger's env points to from then on */
    in = sb_instantiate(instanceName, interface, fmuGUID, log_to_host, (void *)cb, cb->allocateMemory,
                        cb->freeMemory, loggingOn, 1, "fmi2Instantiate");
    if (in == NULL) return NULL;
    {
        fmi2CallbackFunctions *copy = (fmi2CallbackFunctions *)in->allocate(1, sizeof(fmi2CallbackFunctions));
        if (copy == NULL) {
            sb_log(in, SB_ERROR, "logStatusError", "fmi2Instantiate: out of memory");
            sb_free_instance(in);
            return NULL;
        }
        memcpy(copy, cb, sizeof *copy); /* its members are const: copied, not assigned */
        in->env = copy;
    }
    return in;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *in = IN(c);
    if (in == NULL) return;
    in->release(in->env);
    sb_free_instance(in);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    return (fmi2Status)sb_setup(IN(c), startTime, "fmi2SetupExperiment");
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    return (fmi2Status)sb_enter_initialization(IN(c), "fmi2EnterInitializationMode");
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    return (fmi2Status)sb_exit_initialization(IN(c), "fmi2ExitInitializationMode");
}

fmi2Status fmi2Terminate(fmi2Component c) { return (fmi2Status)sb_terminate(IN(c), "fmi2Terminate"); }

fmi2Status fmi2Reset(fmi2Component c) {
    if (c == NULL) return fmi2Error;
    sb_reset(IN(c));
    return fmi2OK;
}

/* --- values -------------------------------------------------------------------------------------- */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    size_t i;
    if (sb_begin_get(IN(c), vr, nvr, value, 'R', "fmi2GetReal")) return fmi2Error;
    for (i = 0; i < nvr; i++) value[i] = IN(c)->st.v[vr[i]];
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    size_t i;
    if (sb_begin_get(IN(c), vr, nvr, value, 'I', "fmi2GetInteger")) return fmi2Error;
    for (i = 0; i < nvr; i++) value[i] = (fmi2Integer)IN(c)->st.v[vr[i]];
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    size_t i;
    if (sb_begin_get(IN(c), vr, nvr, value, 'B', "fmi2GetBoolean")) return fmi2Error;
    for (i = 0; i < nvr; i++) value[i] = IN(c)->st.v[vr[i]] != 0.0 ? fmi2True : fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)vr;
    (void)value;
    if (c == NULL) return fmi2Error;
    return nvr == 0 ? fmi2OK : (fmi2Status)sb_refuse(IN(c), SB_ERROR, "fmi2GetString: this FMU has no String "
                                                     "variables");
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    return (fmi2Status)sb_set_values(IN(c), vr, nvr, value, 'R', "fmi2SetReal");
}

/* Integer and Boolean values go to the core as doubles, in chunks (no allocation) */
static fmi2Status set_converted(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer *value,
                                char type, const char *call) {
    double buf[64];
    size_t i, done = 0;
    SbStatus status = SB_OK, r;
    if (nvr == 0 || vr == NULL || value == NULL) return (fmi2Status)sb_set_values(IN(c), vr, nvr, NULL, type, call);
    while (done < nvr) {
        size_t k = nvr - done < 64 ? nvr - done : 64;
        for (i = 0; i < k; i++) buf[i] = type == 'B' ? (value[done + i] ? 1.0 : 0.0) : (double)value[done + i];
        r = sb_set_values(IN(c), vr + done, k, buf, type, call);
        if (r > status) status = r;
        done += k;
    }
    return (fmi2Status)status;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    return set_converted(c, vr, nvr, value, 'I', "fmi2SetInteger");
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    return set_converted(c, vr, nvr, value, 'B', "fmi2SetBoolean");
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)vr;
    (void)value;
    if (c == NULL) return fmi2Error;
    return nvr == 0 ? fmi2OK : (fmi2Status)sb_refuse(IN(c), SB_ERROR, "fmi2SetString: this FMU has no String "
                                                     "variables");
}

/* --- FMU states ------------------------------------------------------------------------------------ */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    return (fmi2Status)sb_get_state(IN(c), FMUstate, "fmi2GetFMUstate");
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    return (fmi2Status)sb_set_state(IN(c), FMUstate, "fmi2SetFMUstate");
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    return (fmi2Status)sb_free_state(IN(c), FMUstate, "fmi2FreeFMUstate");
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    return (fmi2Status)sb_serialized_size(IN(c), FMUstate, size, "fmi2SerializedFMUstateSize");
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    return (fmi2Status)sb_serialize(IN(c), FMUstate, (unsigned char *)serializedState, size, "fmi2SerializeFMUstate");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    return (fmi2Status)sb_deserialize(IN(c), (const unsigned char *)serializedState, size, FMUstate,
                                      "fmi2DeSerializeFMUstate");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    return (fmi2Status)sb_directional_derivative(IN(c), vUnknown_ref, nUnknown, vKnown_ref, nKnown, dvKnown,
                                                 dvUnknown, "fmi2GetDirectionalDerivative");
}

/* --- Co-Simulation ------------------------------------------------------------------------------------ */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    if (c == NULL) return fmi2Error;
    return (fmi2Status)sb_refuse(IN(c), SB_ERROR, "fmi2SetRealInputDerivatives: inputs are held over each step "
                                 "(canInterpolateInputs = false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    if (c == NULL) return fmi2Error;
    return (fmi2Status)sb_refuse(IN(c), SB_ERROR, "fmi2GetRealOutputDerivatives: not provided "
                                 "(maxOutputDerivativeOrder = 0)");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    return (fmi2Status)sb_do_step(IN(c), currentCommunicationPoint, communicationStepSize, "fmi2DoStep");
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    if (c == NULL) return fmi2Error;
    return (fmi2Status)sb_refuse(IN(c), SB_ERROR, "fmi2CancelStep: steps are synchronous "
                                 "(canRunAsynchronuously = false)");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s; (void)value;
    return c == NULL ? fmi2Error : fmi2Discard; /* no asynchronous steps: nothing to report */
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    if (c == NULL || value == NULL) return fmi2Error;
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = IN(c)->last_successful_time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s; (void)value;
    return c == NULL ? fmi2Error : fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    if (c == NULL || value == NULL) return fmi2Error;
    if (s != fmi2Terminated) return fmi2Discard;
    *value = fmi2False; /* a discarded step can be retried: the slave never ends the simulation itself */
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s; (void)value;
    return c == NULL ? fmi2Error : fmi2Discard;
}

/* --- Model Exchange ------------------------------------------------------------------------------------ */

fmi2Status fmi2EnterEventMode(fmi2Component c) { return (fmi2Status)sb_enter_event_mode(IN(c), "fmi2EnterEventMode"); }

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    int more, terminate, defined;
    double next;
    SbStatus s;
    if (c == NULL) return fmi2Error;
    if (info == NULL) return (fmi2Status)sb_refuse(IN(c), SB_ERROR, "fmi2NewDiscreteStates: fmi2EventInfo is NULL");
    s = sb_update_discrete_states(IN(c), &more, &terminate, &defined, &next, "fmi2NewDiscreteStates");
    if (s != SB_OK) return (fmi2Status)s;
    info->newDiscreteStatesNeeded = more ? fmi2True : fmi2False;
    info->terminateSimulation = terminate ? fmi2True : fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = defined ? fmi2True : fmi2False;
    info->nextEventTime = next;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    return (fmi2Status)sb_enter_continuous_mode(IN(c), "fmi2EnterContinuousTimeMode");
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    int event, terminate;
    SbStatus s;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (c == NULL) return fmi2Error;
    if (enterEventMode == NULL || terminateSimulation == NULL)
        return (fmi2Status)sb_refuse(IN(c), SB_ERROR, "fmi2CompletedIntegratorStep: NULL argument");
    s = sb_completed_integrator_step(IN(c), &event, &terminate, "fmi2CompletedIntegratorStep");
    if (s != SB_OK) return (fmi2Status)s;
    *enterEventMode = event ? fmi2True : fmi2False;
    *terminateSimulation = terminate ? fmi2True : fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) { return (fmi2Status)sb_set_time(IN(c), time, "fmi2SetTime"); }

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    return (fmi2Status)sb_set_x(IN(c), x, nx, "fmi2SetContinuousStates");
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    return (fmi2Status)sb_get_derivatives(IN(c), derivatives, nx, "fmi2GetDerivatives");
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    (void)eventIndicators;
    if (c == NULL) return fmi2Error;
    if (ni == 0) return fmi2OK;
    return (fmi2Status)sb_refuse(IN(c), SB_ERROR, "fmi2GetEventIndicators: this FMU has no event indicators "
                                 "(numberOfEventIndicators = 0; its events are time events)");
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    return (fmi2Status)sb_get_x(IN(c), x, nx, "fmi2GetContinuousStates");
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    return (fmi2Status)sb_get_nominals(IN(c), x_nominal, nx, "fmi2GetNominalsOfContinuousStates");
}
