/* FMI 2.0 co-simulation entry points shared by the C test FMUs of tests/exchange/c_fmus/.
 *
 * These FMUs contain no Python: they check that the master runs FMUs from other tools. A model
 * file defines, before including this header:
 *
 *   MODEL_GUID                      the guid of its modelDescription.xml
 *   N_REAL, N_INTEGER, N_BOOLEAN    number of variables of each type (value reference = index)
 *
 * and after it:
 *
 *   model_defaults(Model *)         start values
 *   model_initialize(Model *)       after parameters are set; returns an error text or NULL
 *   model_outputs(Model *)          recompute outputs that depend directly on inputs
 *   model_step(Model *, t, h)       one communication step; returns an error text or NULL
 *
 * This header declares them and defines the model's data, struct Model: the variables
 * r[N_REAL], i[N_INTEGER], b[N_BOOLEAN] (and s[N_STRING], below), a buffer message[] for the
 * error texts the model returns (model_error fills it), and the model's own fields. Plain data
 * only, so that FMU state is a copy of the struct.
 *
 * Optional, also before including this header:
 *
 *   MODEL_FIELDS                    the model's own fields of struct Model (its other state)
 *   MODEL_MESSAGE_SIZE              the size of message[] (default 200)
 *   N_STRING                        String variables (value reference = index): the model
 *                                   then has char s[N_STRING][VBI_STRING_SIZE] in Model; a
 *                                   string set longer than that is refused (fmi2Error)
 *   MODEL_OWN_STEP                  the model defines fmi2DoStep, fmi2CancelStep, the
 *                                   fmi2Get*Status functions, fmi2Terminate and
 *                                   fmi2FreeInstance itself (to return fmi2Discard, say); it
 *                                   then has no model_step
 *   MODEL_GUARD                     the model defines model_guard(Instance *, const char *),
 *                                   called first in every fmi2Get/Set and FMU state function
 *                                   (to hold a master to the calling sequence of FMI)
 *
 * The headers are the FMI 2.0 standard's own (fmpy ships them in fmpy/c-code; the tests
 * compile with -I there). Arrays of size 0 are not valid C, so a type without variables still
 * declares one unused slot (N_X is at least 1; the value references beyond the real count are
 * simply never used in modelDescription.xml).
 */
#ifndef VBI_FMI2_GLUE_H
#define VBI_FMI2_GLUE_H

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#ifndef VBI_STRING_SIZE
#define VBI_STRING_SIZE 256
#endif
#ifndef MODEL_MESSAGE_SIZE
#define MODEL_MESSAGE_SIZE 200
#endif
#ifndef MODEL_FIELDS
#define MODEL_FIELDS
#endif

typedef struct Model {
    double r[N_REAL];
    int i[N_INTEGER];
    int b[N_BOOLEAN];
#ifdef N_STRING
    char s[N_STRING][VBI_STRING_SIZE];
#endif
    MODEL_FIELDS
    char message[MODEL_MESSAGE_SIZE];
} Model;

static void model_defaults(Model *m);
static const char *model_initialize(Model *m);
static void model_outputs(Model *m);
#ifndef MODEL_OWN_STEP
static const char *model_step(Model *m, double t, double h);
#endif

/* the error text a model function returns: printf-formatted into the model's message[] */
static const char *model_error(Model *m, const char *fmt, ...)
    __attribute__((format(printf, 2, 3)));

static const char *model_error(Model *m, const char *fmt, ...) {
    va_list args;
    va_start(args, fmt);
    vsnprintf(m->message, sizeof m->message, fmt, args);
    va_end(args);
    return m->message;
}

typedef struct {
    Model model;
    fmi2CallbackFunctions cb;
    char name[128];
    int dirty; /* inputs changed since outputs were last computed */
    int logging;
} Instance;

#ifdef MODEL_GUARD
static void model_guard(Instance *inst, const char *function);
#define GUARD(inst) model_guard(inst, __func__)
#else
#define GUARD(inst) (void)(inst)
#endif

static void logf_(Instance *inst, fmi2Status status, const char *category, const char *fmt, ...) {
    char buffer[1024];
    va_list args;
    if (inst == NULL || inst->cb.logger == NULL) return;
    if (status == fmi2OK && !inst->logging) return;
    va_start(args, fmt);
    vsnprintf(buffer, sizeof buffer, fmt, args);
    va_end(args);
    /* "%s" so that a '%' in the text is not read as a format by the host's logger */
    inst->cb.logger(inst->cb.componentEnvironment, inst->name, status, category, "%s", buffer);
}

static fmi2Status fail(Instance *inst, const char *what, const char *message) {
    logf_(inst, fmi2Error, "logStatusError", "%s: %s", what, message);
    return fmi2Error;
}

static void refresh(Instance *inst) {
    if (inst->dirty) {
        model_outputs(&inst->model);
        inst->dirty = 0;
    }
}

/* ------------------------------------------------------------------ inquiry, life cycle */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n,
                               const fmi2String categories[]) {
    (void)n;
    (void)categories;
    ((Instance *)c)->logging = on;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                              fmi2String resources, const fmi2CallbackFunctions *cb,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance *inst;
    (void)resources;
    (void)visible;
    if (cb == NULL || cb->allocateMemory == NULL) return NULL;
    inst = (Instance *)cb->allocateMemory(1, sizeof(Instance));
    if (inst == NULL) return NULL;
    inst->cb = *cb;
    snprintf(inst->name, sizeof inst->name, "%s", name ? name : "?");
    inst->logging = loggingOn;
    if (type != fmi2CoSimulation) {
        fail(inst, "fmi2Instantiate", "only co-simulation is supported");
        cb->freeMemory(inst);
        return NULL;
    }
    if (guid == NULL || strcmp(guid, MODEL_GUID) != 0) {
        fail(inst, "fmi2Instantiate", "guid does not match this binary");
        cb->freeMemory(inst);
        return NULL;
    }
    model_defaults(&inst->model);
    inst->dirty = 1;
    return inst;
}

#ifndef MODEL_OWN_STEP
void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (inst) inst->cb.freeMemory(inst);
}
#endif

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)c, (void)toleranceDefined, (void)tolerance, (void)startTime;
    (void)stopTimeDefined, (void)stopTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *inst = (Instance *)c;
    const char *error = model_initialize(&inst->model);
    if (error) return fail(inst, "fmi2ExitInitializationMode", error);
    inst->dirty = 1;
    return fmi2OK;
}

#ifndef MODEL_OWN_STEP
fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
#endif

fmi2Status fmi2Reset(fmi2Component c) {
    Instance *inst = (Instance *)c;
    model_defaults(&inst->model);
    inst->dirty = 1;
    return fmi2OK;
}

/* ------------------------------------------------------------------ values */
#define CHECK_VR(limit)                                                        \
    GUARD(inst);                                                               \
    for (k = 0; k < nvr; k++)                                                  \
        if (vr[k] >= (limit)) return fail(inst, __func__, "value reference out of range");

/* fmi2Get<Type>: the model's array `field` at the value references, outputs refreshed first */
#define GET_VALUES(function, type, limit, field)                                              \
    fmi2Status function(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,           \
                        type value[]) {                                                       \
        Instance *inst = (Instance *)c;                                                       \
        size_t k;                                                                             \
        CHECK_VR(limit)                                                                       \
        refresh(inst);                                                                        \
        for (k = 0; k < nvr; k++) value[k] = inst->model.field[vr[k]];                        \
        return fmi2OK;                                                                        \
    }

/* fmi2Set<Type>: into the model's array `field`, each value through `convert` */
#define SET_VALUES(function, type, limit, field, convert)                                     \
    fmi2Status function(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,           \
                        const type value[]) {                                                 \
        Instance *inst = (Instance *)c;                                                       \
        size_t k;                                                                             \
        CHECK_VR(limit)                                                                       \
        for (k = 0; k < nvr; k++) inst->model.field[vr[k]] = convert(value[k]);               \
        inst->dirty = 1;                                                                      \
        return fmi2OK;                                                                        \
    }

#define AS_IS(value) (value)
#define AS_BOOLEAN(value) ((value) ? fmi2True : fmi2False)

GET_VALUES(fmi2GetReal, fmi2Real, N_REAL, r)
GET_VALUES(fmi2GetInteger, fmi2Integer, N_INTEGER, i)
GET_VALUES(fmi2GetBoolean, fmi2Boolean, N_BOOLEAN, b)
SET_VALUES(fmi2SetReal, fmi2Real, N_REAL, r, AS_IS)
SET_VALUES(fmi2SetInteger, fmi2Integer, N_INTEGER, i, AS_IS)
SET_VALUES(fmi2SetBoolean, fmi2Boolean, N_BOOLEAN, b, AS_BOOLEAN)

#ifdef N_STRING
GET_VALUES(fmi2GetString, fmi2String, N_STRING, s)

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    Instance *inst = (Instance *)c;
    size_t k;
    CHECK_VR(N_STRING)
    for (k = 0; k < nvr; k++) {
        if (value[k] == NULL) return fail(inst, "fmi2SetString", "null string");
        if (strlen(value[k]) >= VBI_STRING_SIZE) return fail(inst, "fmi2SetString", "too long");
    }
    for (k = 0; k < nvr; k++) snprintf(inst->model.s[vr[k]], VBI_STRING_SIZE, "%s", value[k]);
    inst->dirty = 1;
    return fmi2OK;
}
#else
/* a model without String variables: an empty get or set is fine, any other an error */
#define NO_STRINGS(function, type)                                                            \
    fmi2Status function(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,           \
                        type value[]) {                                                       \
        (void)vr, (void)value;                                                                \
        if (nvr == 0) return fmi2OK;                                                          \
        return fail((Instance *)c, #function, "this FMU has no String variables");            \
    }

NO_STRINGS(fmi2GetString, fmi2String)
NO_STRINGS(fmi2SetString, const fmi2String)
#endif

/* ------------------------------------------------------------------ FMU state: a copy */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    Instance *inst = (Instance *)c;
    GUARD(inst);
    Model *copy = (Model *)(*state ? *state : inst->cb.allocateMemory(1, sizeof(Model)));
    if (copy == NULL) return fail(inst, "fmi2GetFMUstate", "out of memory");
    refresh(inst);
    *copy = inst->model;
    *state = copy;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    Instance *inst = (Instance *)c;
    GUARD(inst);
    if (state == NULL) return fail(inst, "fmi2SetFMUstate", "null state");
    inst->model = *(Model *)state;
    inst->dirty = 0;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    Instance *inst = (Instance *)c;
    GUARD(inst);
    if (state && *state) {
        inst->cb.freeMemory(*state);
        *state = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    (void)c, (void)state;
    *size = sizeof(Model);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[],
                                 size_t size) {
    if (size < sizeof(Model)) return fail((Instance *)c, "fmi2SerializeFMUstate", "too small");
    memcpy(bytes, state, sizeof(Model));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                   fmi2FMUstate *state) {
    Instance *inst = (Instance *)c;
    if (size != sizeof(Model)) return fail(inst, "fmi2DeSerializeFMUstate", "size mismatch");
    if (*state == NULL) *state = inst->cb.allocateMemory(1, sizeof(Model));
    if (*state == NULL) return fail(inst, "fmi2DeSerializeFMUstate", "out of memory");
    memcpy(*state, bytes, sizeof(Model));
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[],
                                        size_t nu, const fmi2ValueReference z[], size_t nz,
                                        const fmi2Real du[], fmi2Real dz[]) {
    (void)u, (void)nu, (void)z, (void)nz, (void)du, (void)dz;
    return fail((Instance *)c, "fmi2GetDirectionalDerivative", "not provided");
}

/* ------------------------------------------------------------------ co-simulation */
/* fmi2Get<Kind>Status with nothing to tell (no asynchronous step): `none` and fmi2Discard;
 * a model with its own step uses it for the kinds it does not answer */
#define NO_STATUS(function, type, none)                                                       \
    fmi2Status function(fmi2Component c, const fmi2StatusKind s, type *value) {               \
        GUARD((Instance *)c);                                                                 \
        (void)s;                                                                              \
        *value = none;                                                                        \
        return fmi2Discard;                                                                   \
    }

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    return fail((Instance *)c, "fmi2SetRealInputDerivatives", "not provided");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    return fail((Instance *)c, "fmi2GetRealOutputDerivatives", "not provided");
}

#ifndef MODEL_OWN_STEP
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Instance *inst = (Instance *)c;
    const char *error;
    (void)noSetPrior;
    if (!(h > 0.0)) return fail(inst, "fmi2DoStep", "communication step must be > 0");
    error = model_step(&inst->model, t, h);
    if (error) {
        logf_(inst, fmi2Error, "logStatusError", "fmi2DoStep at t=%g s: %s", t, error);
        return fmi2Error;
    }
    inst->dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }

NO_STATUS(fmi2GetStatus, fmi2Status, fmi2OK)
NO_STATUS(fmi2GetRealStatus, fmi2Real, 0.0)
NO_STATUS(fmi2GetIntegerStatus, fmi2Integer, 0)
NO_STATUS(fmi2GetBooleanStatus, fmi2Boolean, fmi2False)
NO_STATUS(fmi2GetStringStatus, fmi2String, "")
#endif /* MODEL_OWN_STEP */

#endif /* VBI_FMI2_GLUE_H */
