/* BumpRoadC: a level road with one cosine bump, in C, implementing the road interface of
 * docs/conventions.md for one query point (point[1].x, point[1].y -> point[1].r, point[1].drdx).
 *
 * Its outputs depend on its inputs now (direct feed-through, declared in ModelStructure), so it
 * checks that the master steps it after the vehicle that asks it, and re-evaluates it at the
 * vehicle's new position. Profile, with a = bump_height, L = bump_length, s = x - bump_x0:
 *
 *   r(x) = a/2 * (1 - cos(2*pi*s/L))  for 0 <= s <= L,  0 elsewhere;  r'(x) = dr/dx.
 */
#include <math.h>

#define MODEL_GUID "{6f1a3c2e-vbi-bumproad-c-0001}"
#define N_REAL 7
#define N_INTEGER 1
#define N_BOOLEAN 1

enum { PX, PY, R, DRDX, X0, LENGTH, HEIGHT };

#include "fmi2_glue.h"

static const double PI = 3.14159265358979323846;

static void model_defaults(Model *m) {
    memset(m, 0, sizeof *m);
    m->r[X0] = 10.0;
    m->r[LENGTH] = 2.0;
    m->r[HEIGHT] = 0.02;
}

static const char *model_initialize(Model *m) {
    if (!(isfinite(m->r[LENGTH]) && m->r[LENGTH] > 0.0)) {
        return model_error(m, "BumpRoadC: parameter bump_length = %g must be > 0", m->r[LENGTH]);
    }
    if (!isfinite(m->r[X0]) || !isfinite(m->r[HEIGHT])) {
        return model_error(m, "BumpRoadC: bump_x0 and bump_height must be finite");
    }
    return NULL;
}

static void model_outputs(Model *m) {
    double s = m->r[PX] - m->r[X0], L = m->r[LENGTH], a = m->r[HEIGHT];
    if (s >= 0.0 && s <= L) {
        m->r[R] = 0.5 * a * (1.0 - cos(2.0 * PI * s / L));
        m->r[DRDX] = a * PI / L * sin(2.0 * PI * s / L);
    } else {
        m->r[R] = 0.0;
        m->r[DRDX] = 0.0;
    }
}

static const char *model_step(Model *m, double t, double h) {
    (void)t, (void)h;
    if (!isfinite(m->r[PX])) {
        return model_error(m, "BumpRoadC: input point[1].x = %g is not finite", m->r[PX]);
    }
    return NULL; /* no state: the road is a function of position */
}
