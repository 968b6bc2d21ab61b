/* Loading an extracted FMI 2.0 FMU in a plain C host (shared by chost.c, fmucheck.c and mecheck.c), for
 * Co-Simulation (load) or Model Exchange (load_as).
 *
 * The model identifier, GUID and value references are read from modelDescription.xml with a plain
 * text search (our FMUs write name="..." before valueReference="..."). Built against the FMI 2.0
 * headers that FMPy ships (fmpy/c-code). Compiled for Windows (MinGW-w64: _WIN32), it loads the FMU's
 * binaries/win64/<modelIdentifier>.dll with LoadLibrary instead. */
#ifndef FMULOAD_H
#define FMULOAD_H

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef _WIN32
#include <windows.h>
#define FMU_PLATFORM "win64"
#define FMU_SUFFIX ".dll"
static void *dlopen_(const char *path) { return (void *)LoadLibraryA(path); }
static void *dlsym(void *lib, const char *name) {
    FARPROC p = GetProcAddress((HMODULE)lib, name);
    void *q;
    memcpy(&q, &p, sizeof q); /* a function pointer as a data pointer, as dlsym returns it */
    return q;
}
static int dlclose(void *lib) { return FreeLibrary((HMODULE)lib) ? 0 : 1; }
static const char *dlerror(void) {
    static char buf[32];
    snprintf(buf, sizeof buf, "error %lu", (unsigned long)GetLastError());
    return buf;
}
#else
#include <dlfcn.h>
#define FMU_PLATFORM "linux64"
#define FMU_SUFFIX ".so"
static void *dlopen_(const char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
#endif
#include "fmi2Functions.h"
#include "mdread.h"

typedef struct {
    void *lib;
    fmi2Component c;
    char id[256], guid[128], uri[4200];
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *freeInstance;
    fmi2SetupExperimentTYPE *setupExperiment;
    fmi2EnterInitializationModeTYPE *enterInit;
    fmi2ExitInitializationModeTYPE *exitInit;
    fmi2TerminateTYPE *terminate;
    fmi2ResetTYPE *reset;
    fmi2GetRealTYPE *getReal;
    fmi2SetRealTYPE *setReal;
    fmi2GetIntegerTYPE *getInteger;
    fmi2SetIntegerTYPE *setInteger;
    fmi2SetBooleanTYPE *setBoolean;
    fmi2DoStepTYPE *doStep;
    fmi2GetFMUstateTYPE *getState;
    fmi2SetFMUstateTYPE *setState;
    fmi2FreeFMUstateTYPE *freeState;
    fmi2SerializedFMUstateSizeTYPE *stateSize;
    fmi2SerializeFMUstateTYPE *serialize;
    fmi2DeSerializeFMUstateTYPE *deserialize;
    fmi2GetRealStatusTYPE *getRealStatus;
    /* Model Exchange (NULL if the FMU does not export them) */
    fmi2EnterEventModeTYPE *enterEventMode;
    fmi2NewDiscreteStatesTYPE *newDiscreteStates;
    fmi2EnterContinuousTimeModeTYPE *enterContinuousTimeMode;
    fmi2CompletedIntegratorStepTYPE *completedIntegratorStep;
    fmi2SetTimeTYPE *setTime;
    fmi2SetContinuousStatesTYPE *setContinuousStates;
    fmi2GetDerivativesTYPE *getDerivatives;
    fmi2GetContinuousStatesTYPE *getContinuousStates;
    fmi2GetNominalsOfContinuousStatesTYPE *getNominals;
} Fmu;

static void *sym(void *lib, const char *name, int required) {
    void *p = dlsym(lib, name);
    if (!p && required) { fprintf(stderr, "missing symbol %s\n", name); exit(1); }
    return p;
}

/* load the FMU in `dir` (binaries/linux64/<modelIdentifier>.so, or win64/....dll) and instantiate it for
 * `type` (fmi2CoSimulation or fmi2ModelExchange) */
static void load_as(Fmu *m, const char *dir, const char *instance, const fmi2CallbackFunctions *cb, fmi2Type type) {
    char path[4500];
    md_attribute(dir, "modelIdentifier=\"", m->id, sizeof m->id);
    md_attribute(dir, "guid=\"", m->guid, sizeof m->guid);
    snprintf(path, sizeof path, "%s/binaries/" FMU_PLATFORM "/%s" FMU_SUFFIX, dir, m->id);
    m->lib = dlopen_(path);
    if (!m->lib) { fprintf(stderr, "dlopen %s: %s\n", path, dlerror()); exit(1); }
    m->instantiate = (fmi2InstantiateTYPE *)sym(m->lib, "fmi2Instantiate", 1);
    m->freeInstance = (fmi2FreeInstanceTYPE *)sym(m->lib, "fmi2FreeInstance", 1);
    m->setupExperiment = (fmi2SetupExperimentTYPE *)sym(m->lib, "fmi2SetupExperiment", 1);
    m->enterInit = (fmi2EnterInitializationModeTYPE *)sym(m->lib, "fmi2EnterInitializationMode", 1);
    m->exitInit = (fmi2ExitInitializationModeTYPE *)sym(m->lib, "fmi2ExitInitializationMode", 1);
    m->terminate = (fmi2TerminateTYPE *)sym(m->lib, "fmi2Terminate", 1);
    m->reset = (fmi2ResetTYPE *)sym(m->lib, "fmi2Reset", 1);
    m->getReal = (fmi2GetRealTYPE *)sym(m->lib, "fmi2GetReal", 1);
    m->setReal = (fmi2SetRealTYPE *)sym(m->lib, "fmi2SetReal", 1);
    m->getInteger = (fmi2GetIntegerTYPE *)sym(m->lib, "fmi2GetInteger", 1);
    m->setInteger = (fmi2SetIntegerTYPE *)sym(m->lib, "fmi2SetInteger", 1);
    m->setBoolean = (fmi2SetBooleanTYPE *)sym(m->lib, "fmi2SetBoolean", 1);
    m->doStep = (fmi2DoStepTYPE *)sym(m->lib, "fmi2DoStep", 1);
    m->getState = (fmi2GetFMUstateTYPE *)sym(m->lib, "fmi2GetFMUstate", 0);
    m->setState = (fmi2SetFMUstateTYPE *)sym(m->lib, "fmi2SetFMUstate", 0);
    m->freeState = (fmi2FreeFMUstateTYPE *)sym(m->lib, "fmi2FreeFMUstate", 0);
    m->stateSize = (fmi2SerializedFMUstateSizeTYPE *)sym(m->lib, "fmi2SerializedFMUstateSize", 0);
    m->serialize = (fmi2SerializeFMUstateTYPE *)sym(m->lib, "fmi2SerializeFMUstate", 0);
    m->deserialize = (fmi2DeSerializeFMUstateTYPE *)sym(m->lib, "fmi2DeSerializeFMUstate", 0);
    m->getRealStatus = (fmi2GetRealStatusTYPE *)sym(m->lib, "fmi2GetRealStatus", 0);
    m->enterEventMode = (fmi2EnterEventModeTYPE *)sym(m->lib, "fmi2EnterEventMode", 0);
    m->newDiscreteStates = (fmi2NewDiscreteStatesTYPE *)sym(m->lib, "fmi2NewDiscreteStates", 0);
    m->enterContinuousTimeMode = (fmi2EnterContinuousTimeModeTYPE *)sym(m->lib, "fmi2EnterContinuousTimeMode", 0);
    m->completedIntegratorStep = (fmi2CompletedIntegratorStepTYPE *)sym(m->lib, "fmi2CompletedIntegratorStep", 0);
    m->setTime = (fmi2SetTimeTYPE *)sym(m->lib, "fmi2SetTime", 0);
    m->setContinuousStates = (fmi2SetContinuousStatesTYPE *)sym(m->lib, "fmi2SetContinuousStates", 0);
    m->getDerivatives = (fmi2GetDerivativesTYPE *)sym(m->lib, "fmi2GetDerivatives", 0);
    m->getContinuousStates = (fmi2GetContinuousStatesTYPE *)sym(m->lib, "fmi2GetContinuousStates", 0);
    m->getNominals = (fmi2GetNominalsOfContinuousStatesTYPE *)sym(m->lib, "fmi2GetNominalsOfContinuousStates", 0);
    snprintf(m->uri, sizeof m->uri, "file://%s/resources", dir);
    m->c = m->instantiate(instance, type, m->guid, m->uri, cb, fmi2False, fmi2True);
    if (!m->c) { fprintf(stderr, "fmi2Instantiate %s failed\n", m->id); exit(1); }
}

static void load(Fmu *m, const char *dir, const char *instance, const fmi2CallbackFunctions *cb) {
    load_as(m, dir, instance, cb, fmi2CoSimulation);
}

#endif
