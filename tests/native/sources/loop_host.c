/* A closed loop of the five FMUs (plant -> observers -> controller -> plant), printed bit for bit.
 *
 * Every sample k (t_k = k Ts, one doStep of Ts each): the three observers get the plant's q, qd and
 * u_applied, the controller q, qd and HPDOb2's tau_hat, the plant the controller's u; after each
 * doStep every output of every FMU is printed as the 16 hex digits of its IEEE double, one line per
 * sample.  The plant runs with its nonlinear terms on (Coulomb friction, gravity, a periodic load),
 * an encoder and velocity noise, so sin, cos, exp, log, tanh, sqrt and rint are all in the loop.
 *
 * Two builds of this one file (FMI 2.0 or 3.0: -DHOST_FMI=2|3):
 *   - linked (-DHOST_LINKED): the five FMUs' entry files <Name>_fmu.c are compiled into the same
 *     program, each with -DFMI<v>_FUNCTION_PREFIX=<Name>_; the table below takes their addresses;
 *   - loaded: the FMUs' shared libraries <dir>/<Name>.so (argv[1]) through dlopen, RTLD_LOCAL.
 * The host does no arithmetic on the values it passes, so its own compile flags cannot change them.
 * loop_config.h (written by the test) gives the tokens, value references and parameter values.
 * Usage: loop_host [<binaries dir>] <samples>
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#if HOST_FMI == 2
#include "fmi2FunctionTypes.h"
#else
#include "fmi3FunctionTypes.h"
#endif
#include "loop_config.h"

#ifndef HOST_LINKED
#include <dlfcn.h>
#endif

#if HOST_FMI == 2
typedef struct {
    fmi2InstantiateTYPE *instantiate;
    fmi2SetupExperimentTYPE *setup_experiment;
    fmi2EnterInitializationModeTYPE *enter_initialization;
    fmi2ExitInitializationModeTYPE *exit_initialization;
    fmi2SetRealTYPE *set_real;
    fmi2SetIntegerTYPE *set_integer;
    fmi2GetRealTYPE *get_real;
    fmi2DoStepTYPE *do_step;
    fmi2FreeInstanceTYPE *free_instance;
} Api;
#define API_FUNCTIONS(P) \
    {P##fmi2Instantiate, P##fmi2SetupExperiment, P##fmi2EnterInitializationMode, P##fmi2ExitInitializationMode, \
     P##fmi2SetReal, P##fmi2SetInteger, P##fmi2GetReal, P##fmi2DoStep, P##fmi2FreeInstance}
#define API_DECLARE(P)                                                                                          \
    fmi2InstantiateTYPE P##fmi2Instantiate; fmi2SetupExperimentTYPE P##fmi2SetupExperiment;                     \
    fmi2EnterInitializationModeTYPE P##fmi2EnterInitializationMode;                                             \
    fmi2ExitInitializationModeTYPE P##fmi2ExitInitializationMode; fmi2SetRealTYPE P##fmi2SetReal;              \
    fmi2SetIntegerTYPE P##fmi2SetInteger; fmi2GetRealTYPE P##fmi2GetReal; fmi2DoStepTYPE P##fmi2DoStep;        \
    fmi2FreeInstanceTYPE P##fmi2FreeInstance;
static const char *const API_NAMES[] = {"fmi2Instantiate", "fmi2SetupExperiment", "fmi2EnterInitializationMode",
                                        "fmi2ExitInitializationMode", "fmi2SetReal", "fmi2SetInteger",
                                        "fmi2GetReal", "fmi2DoStep", "fmi2FreeInstance"};
typedef fmi2Component Instance;
#define OK fmi2OK
#else
typedef struct {
    fmi3InstantiateCoSimulationTYPE *instantiate;
    fmi3EnterInitializationModeTYPE *enter_initialization;
    fmi3ExitInitializationModeTYPE *exit_initialization;
    fmi3SetFloat64TYPE *set_real;
    fmi3SetInt32TYPE *set_integer;
    fmi3GetFloat64TYPE *get_real;
    fmi3DoStepTYPE *do_step;
    fmi3FreeInstanceTYPE *free_instance;
} Api;
#define API_FUNCTIONS(P) \
    {P##fmi3InstantiateCoSimulation, P##fmi3EnterInitializationMode, P##fmi3ExitInitializationMode, \
     P##fmi3SetFloat64, P##fmi3SetInt32, P##fmi3GetFloat64, P##fmi3DoStep, P##fmi3FreeInstance}
#define API_DECLARE(P)                                                                                          \
    fmi3InstantiateCoSimulationTYPE P##fmi3InstantiateCoSimulation;                                            \
    fmi3EnterInitializationModeTYPE P##fmi3EnterInitializationMode;                                             \
    fmi3ExitInitializationModeTYPE P##fmi3ExitInitializationMode; fmi3SetFloat64TYPE P##fmi3SetFloat64;        \
    fmi3SetInt32TYPE P##fmi3SetInt32; fmi3GetFloat64TYPE P##fmi3GetFloat64; fmi3DoStepTYPE P##fmi3DoStep;      \
    fmi3FreeInstanceTYPE P##fmi3FreeInstance;
static const char *const API_NAMES[] = {"fmi3InstantiateCoSimulation", "fmi3EnterInitializationMode",
                                        "fmi3ExitInitializationMode", "fmi3SetFloat64", "fmi3SetInt32",
                                        "fmi3GetFloat64", "fmi3DoStep", "fmi3FreeInstance"};
typedef fmi3Instance Instance;
#define OK fmi3OK
#endif

#ifdef HOST_LINKED
API_DECLARE(ConventionalDOb_)
API_DECLARE(HPDOb1_)
API_DECLARE(HPDOb2_)
API_DECLARE(ServoPlant_)
API_DECLARE(PDController_)
static Api apis[N_FMUS] = {API_FUNCTIONS(ConventionalDOb_), API_FUNCTIONS(HPDOb1_), API_FUNCTIONS(HPDOb2_),
                           API_FUNCTIONS(ServoPlant_), API_FUNCTIONS(PDController_)};
#else
static Api apis[N_FMUS];

static void load(const char *dir) {
    char path[4096];
    int i;
    size_t f;
    for (i = 0; i < N_FMUS; i++) {
        void *library;
        snprintf(path, sizeof path, "%s/%s.so", dir, FMU_NAMES[i]);
        library = dlopen(path, RTLD_NOW | RTLD_LOCAL);
        if (!library) {
            fprintf(stderr, "loop_host: %s\n", dlerror());
            exit(1);
        }
        for (f = 0; f < sizeof API_NAMES / sizeof API_NAMES[0]; f++) {
            void *symbol = dlsym(library, API_NAMES[f]);
            if (!symbol) {
                fprintf(stderr, "loop_host: %s has no %s\n", path, API_NAMES[f]);
                exit(1);
            }
            memcpy((char *)&apis[i] + f * sizeof(void (*)(void)), &symbol, sizeof symbol);
        }
    }
}
#endif

#if HOST_FMI == 2
static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)env;
    (void)category;
    if (status != fmi2OK) fprintf(stderr, "%s [%d]: %s\n", name, (int)status, message);
}
static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
#else
static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    (void)env;
    (void)category;
    if (status != fmi3OK) fprintf(stderr, "[%d]: %s\n", (int)status, message);
}
#endif

static void check(int status, const char *what, int i) {
    if (status != OK) {
        fprintf(stderr, "loop_host: %s of %s returned %d\n", what, FMU_NAMES[i], status);
        exit(1);
    }
}

static Instance instantiate(int i) {
    Instance c;
#if HOST_FMI == 2
    c = apis[i].instantiate(FMU_NAMES[i], fmi2CoSimulation, FMU_TOKENS[i], "", &callbacks, fmi2False, fmi2False);
#else
    c = apis[i].instantiate(FMU_NAMES[i], FMU_TOKENS[i], "", fmi3False, fmi3False, fmi3False, fmi3False, NULL, 0, NULL,
                            logger, NULL);
#endif
    if (!c) {
        fprintf(stderr, "loop_host: instantiating %s failed\n", FMU_NAMES[i]);
        exit(1);
    }
    return c;
}

static void set(int i, Instance c, const unsigned *vr, const double *value, size_t n) {
    if (n == 0) return;
#if HOST_FMI == 2
    check(apis[i].set_real(c, vr, n, value), "set", i);
#else
    check(apis[i].set_real(c, vr, n, value, n), "set", i);
#endif
}

static void get(int i, Instance c, const unsigned *vr, double *value, size_t n) {
#if HOST_FMI == 2
    check(apis[i].get_real(c, vr, n, value), "get", i);
#else
    check(apis[i].get_real(c, vr, n, value, n), "get", i);
#endif
}

static void step(int i, Instance c, double t, double h) {
#if HOST_FMI == 2
    check(apis[i].do_step(c, t, h, fmi2True), "doStep", i);
#else
    fmi3Boolean event, terminate, early;
    fmi3Float64 last;
    check(apis[i].do_step(c, t, h, fmi3True, &event, &terminate, &early, &last), "doStep", i);
#endif
}

int main(int argc, char **argv) {
    Instance c[N_FMUS];
    double out[N_FMUS][MAX_OUTPUTS];
    int i, j;
    long k, n;
#ifdef HOST_LINKED
    if (argc != 2) return 2;
    n = atol(argv[1]);
#else
    if (argc != 3) return 2;
    load(argv[1]);
    n = atol(argv[2]);
#endif
    for (i = 0; i < N_FMUS; i++) {
        c[i] = instantiate(i);
#if HOST_FMI == 2
        check(apis[i].setup_experiment(c[i], fmi2False, 0.0, 0.0, fmi2False, 0.0), "setupExperiment", i);
        check(apis[i].enter_initialization(c[i]), "enterInitializationMode", i);
#else
        check(apis[i].enter_initialization(c[i], fmi3False, 0.0, 0.0, fmi3False, 0.0), "enterInitializationMode", i);
#endif
    }
    set(PLANT, c[PLANT], PLANT_REAL_VR, PLANT_REAL, sizeof PLANT_REAL / sizeof PLANT_REAL[0]);
#if HOST_FMI == 2
    check(apis[PLANT].set_integer(c[PLANT], PLANT_INT_VR, 2, PLANT_INT), "setInteger", PLANT);
#else
    check(apis[PLANT].set_integer(c[PLANT], PLANT_INT_VR, 2, PLANT_INT, 2), "setInt32", PLANT);
#endif
    for (i = 0; i < N_FMUS; i++) {
        check(apis[i].exit_initialization(c[i]), "exitInitializationMode", i);
        get(i, c[i], VR_OUT[i], out[i], N_OUT[i]);
    }
    for (k = 0; k < n; k++) {
        double t = (double)k * TS, in[3];
        for (i = 0; i < 3; i++) { /* the observers: q, qd, u_applied of the plant */
            in[0] = out[PLANT][0], in[1] = out[PLANT][1], in[2] = out[PLANT][2];
            set(i, c[i], VR_IN[i], in, 3);
            step(i, c[i], t, TS);
            get(i, c[i], VR_OUT[i], out[i], N_OUT[i]);
        }
        in[0] = out[PLANT][0], in[1] = out[PLANT][1], in[2] = out[FEEDBACK][0]; /* the controller */
        set(PD, c[PD], VR_IN[PD], in, 3);
        step(PD, c[PD], t, TS);
        get(PD, c[PD], VR_OUT[PD], out[PD], N_OUT[PD]);
        set(PLANT, c[PLANT], VR_IN[PLANT], &out[PD][0], 1); /* the plant: the controller's u */
        step(PLANT, c[PLANT], t, TS);
        get(PLANT, c[PLANT], VR_OUT[PLANT], out[PLANT], N_OUT[PLANT]);
        for (i = 0; i < N_FMUS; i++)
            for (j = 0; j < (int)N_OUT[i]; j++) {
                uint64_t bits;
                memcpy(&bits, &out[i][j], sizeof bits);
                printf("%016llx%c", (unsigned long long)bits, i == N_FMUS - 1 && j == (int)N_OUT[i] - 1 ? '\n' : ' ');
            }
    }
    for (i = 0; i < N_FMUS; i++) apis[i].free_instance(c[i]);
    return 0;
}
