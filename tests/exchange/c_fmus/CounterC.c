/* CounterC: counts its steps and stops at a limit, with the FMI status its parameter on_limit
 * names: what a master must do with each status doStep can return (docs/master.md).
 *
 * Every step below the limit adds 1 to count and returns fmi2OK; time is the time reached.
 * The step that would pass the limit returns, by on_limit:
 *
 *   0  fmi2Discard with fmi2Terminated true: the FMU ends the simulation. Its last successful
 *      time (fmi2GetRealStatus(fmi2LastSuccessfulTime)) is t + fraction*h: the part of the
 *      refused step it did (fraction = 0: none of it)
 *   1  fmi2Discard with fmi2Terminated false: the step was not taken, the FMU could go on
 *   2  fmi2Error      3  fmi2Fatal      4  fmi2Warning (the step is taken: count goes on)
 *   5  fmi2Pending (as an asynchronous step would; this FMU cannot run asynchronously)
 *
 * It holds its master to the rules of FMI 2.0 (section 2.1.3): after fmi2Error only
 * fmi2FreeInstance and fmi2Reset may be called, after fmi2Fatal nothing at all. A call that
 * breaks them prints "CounterC: ... called after ..." on stderr and aborts the process.
 */
#include <math.h>

#define MODEL_GUID "{6f1a3c2e-vbi-counter-c-0001}"
#define N_REAL 3
#define N_INTEGER 3
#define N_BOOLEAN 1
#define MODEL_OWN_STEP
#define MODEL_GUARD

enum { FRACTION, TIME, U };
enum { LIMIT, ON_LIMIT, COUNT };
enum { DONE };

#define MODEL_FIELDS                                                                  \
    int terminated;   /* fmi2Terminated */                                            \
    double last_time; /* fmi2LastSuccessfulTime */                                    \
    int worst;        /* the worst status returned so far */

#include "fmi2_glue.h"

static void model_defaults(Model *m) {
    memset(m, 0, sizeof *m);
    m->i[LIMIT] = 5;
}

static const char *model_initialize(Model *m) {
    if (m->i[ON_LIMIT] < 0 || m->i[ON_LIMIT] > 5) {
        return model_error(m, "CounterC: on_limit = %d must be 0..5", m->i[ON_LIMIT]);
    }
    if (!(m->r[FRACTION] >= 0.0 && m->r[FRACTION] <= 1.0)) {
        return model_error(m, "CounterC: fraction = %g must be in [0, 1]", m->r[FRACTION]);
    }
    return NULL;
}

static void model_outputs(Model *m) { m->b[DONE] = m->i[COUNT] >= m->i[LIMIT]; }

/* abort if the master calls `what` after a status that forbids it */
static void police(Instance *inst, const char *what, int allowed_after_error) {
    if (inst->model.worst == fmi2Fatal || (inst->model.worst == fmi2Error && !allowed_after_error)) {
        fprintf(stderr, "CounterC: %s called after %s\n", what,
                inst->model.worst == fmi2Fatal ? "fmi2Fatal" : "fmi2Error");
        abort();
    }
}

static void model_guard(Instance *inst, const char *function) { police(inst, function, 0); }

static fmi2Status returned(Instance *inst, fmi2Status status) {
    if ((int)status > inst->model.worst) inst->model.worst = (int)status;
    return status;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Instance *inst = (Instance *)c;
    Model *m = &inst->model;
    (void)noSetPrior;
    police(inst, "fmi2DoStep", 0);
    if (!(h > 0.0)) return returned(inst, fail(inst, "fmi2DoStep", "step must be > 0"));
    if (m->terminated)
        return returned(inst, fail(inst, "fmi2DoStep", "the simulation was terminated"));
    if (m->i[COUNT] < m->i[LIMIT]) {
        m->i[COUNT] += 1;
        m->r[TIME] = t + h;
        m->last_time = t + h;
        inst->dirty = 1;
        return fmi2OK;
    }
    switch (m->i[ON_LIMIT]) {
    case 0:
        m->terminated = 1;
        m->last_time = t + m->r[FRACTION] * h;
        m->r[TIME] = m->last_time;
        logf_(inst, fmi2Discard, "logStatusDiscard", "count reached its limit %d at t=%g s",
              m->i[LIMIT], m->last_time);
        return returned(inst, fmi2Discard);
    case 1:
        m->last_time = t;
        logf_(inst, fmi2Discard, "logStatusDiscard", "cannot count past %d", m->i[LIMIT]);
        return returned(inst, fmi2Discard);
    case 2:
        logf_(inst, fmi2Error, "logStatusError", "count reached its limit %d", m->i[LIMIT]);
        return returned(inst, fmi2Error);
    case 3:
        logf_(inst, fmi2Fatal, "logStatusFatal", "count reached its limit %d", m->i[LIMIT]);
        return returned(inst, fmi2Fatal);
    case 4:
        m->i[COUNT] += 1;
        m->r[TIME] = t + h;
        m->last_time = t + h;
        inst->dirty = 1;
        logf_(inst, fmi2Warning, "logStatusWarning", "count %d is past its limit %d",
              m->i[COUNT], m->i[LIMIT]);
        return returned(inst, fmi2Warning);
    default:
        return returned(inst, fmi2Pending);
    }
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    police((Instance *)c, "fmi2CancelStep", 0);
    return fmi2OK;
}

/* a status inquiry answered for the one kind `kind` (fmi2Discard for any other) */
#define ANSWER_STATUS(function, type, kind, answer)                                           \
    fmi2Status function(fmi2Component c, const fmi2StatusKind s, type *value) {               \
        Instance *inst = (Instance *)c;                                                       \
        police(inst, #function, 0);                                                           \
        if (s != kind) return fmi2Discard;                                                    \
        *value = answer;                                                                      \
        return fmi2OK;                                                                        \
    }

ANSWER_STATUS(fmi2GetStatus, fmi2Status, fmi2DoStepStatus,
              inst->model.worst == (int)fmi2Pending ? fmi2Pending : fmi2OK)
ANSWER_STATUS(fmi2GetRealStatus, fmi2Real, fmi2LastSuccessfulTime, inst->model.last_time)
ANSWER_STATUS(fmi2GetBooleanStatus, fmi2Boolean, fmi2Terminated,
              inst->model.terminated ? fmi2True : fmi2False)
NO_STATUS(fmi2GetIntegerStatus, fmi2Integer, 0)
NO_STATUS(fmi2GetStringStatus, fmi2String, "")

fmi2Status fmi2Terminate(fmi2Component c) {
    police((Instance *)c, "fmi2Terminate", 0);
    return fmi2OK;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (inst == NULL) return;
    police(inst, "fmi2FreeInstance", 1);
    inst->cb.freeMemory(inst);
}
