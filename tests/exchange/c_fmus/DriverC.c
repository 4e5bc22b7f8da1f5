/* DriverC: one vehicle at constant speed, in C: the traffic interface of docs/conventions.md
 * for a single slot (slot[1].active/type/lane/y/x/v). x(t) = x0 + speed*t, lane centre
 * y = -1.875 m (lane 1) or +1.875 m (lane 2). Its only state is the time reached, so FMU state
 * get/set is a copy like every C test FMU's.
 */
#include <math.h>

#define MODEL_GUID "{6f1a3c2e-vbi-driver-c-0001}"
#define N_REAL 6
#define N_INTEGER 4
#define N_BOOLEAN 1

enum { SY, SX, SV, X0, SPEED, TIME };
enum { STYPE, SLANE, LANE, TYPE };
enum { SACTIVE };

#include "fmi2_glue.h"

static void model_defaults(Model *m) {
    memset(m, 0, sizeof *m);
    m->r[SPEED] = 10.0;
    m->r[SY] = -1.875;
    m->i[LANE] = m->i[SLANE] = 1;
    m->i[TYPE] = m->i[STYPE] = 2;
    m->b[SACTIVE] = 1;
}

static void model_outputs(Model *m) {
    m->r[SX] = m->r[X0] + m->r[SPEED] * m->r[TIME];
    m->r[SV] = m->r[SPEED];
    m->r[SY] = m->i[LANE] == 2 ? 1.875 : -1.875;
    m->i[SLANE] = m->i[LANE];
    m->i[STYPE] = m->i[TYPE];
    m->b[SACTIVE] = 1;
}

static const char *model_initialize(Model *m) {
    if (!(isfinite(m->r[SPEED]) && m->r[SPEED] >= 0.0)) {
        return model_error(m, "DriverC: parameter speed = %g must be >= 0", m->r[SPEED]);
    }
    if (m->i[LANE] != 1 && m->i[LANE] != 2) {
        return model_error(m, "DriverC: parameter lane = %d must be 1 or 2", m->i[LANE]);
    }
    m->r[TIME] = 0.0;
    return NULL;
}

static const char *model_step(Model *m, double t, double h) {
    m->r[TIME] = t + h;
    return NULL;
}
