/* The fleet's step of fmus/wheelloads/fleet.py, compiled: every traffic slot's vehicle driven
 * along the road in one call, with the vehicles' own per-vehicle kernels (included below) and
 * the road's query. Fleet.step (with Fleet.deck_changed and the count of the slots that stay,
 * arrive or leave) and Fleet._write (their Python is the definition and the tests'
 * reference; tests/unit/test_wheelloads_fleet.py checks the two agree to round-off).
 *
 * What stays in Python: a slot's activation and deactivation (static equilibrium, the truck's
 * S-path draw), the vehicles' propagators (scipy expm; Truck18Kernel.use, QuarterCarKernel.use
 * point each vehicle's struct at those of its speed and sub-step). fleet_step first checks
 * that every stepping truck's propagators are those of its speed's grid point and names the
 * trucks whose are not, so that Python is asked only when a truck's speed crosses a grid
 * point. Everything is owned by Python; fleet_t only points at it. Units SI, signs as in the
 * vehicle kernels (Fz > 0 down).
 */
#include <stddef.h>
#include <stdint.h>

#include "../road/road_kernel.c"
#include "../vehicles/quarter_car_kernel.c"
#include "../vehicles/truck18_kernel.c"

#define FLEET_QC 0
#define FLEET_T18 1
#define FLEET_STALE (-1) /* fleet_step: some trucks' propagators are for another speed */

typedef struct {
    int64_t n_slots;
    const int64_t *kind;        /* per slot: FLEET_QC or FLEET_T18 */
    const int64_t *first_wheel; /* per slot: its first wheel in the wheel arrays */
    /* per slot: the vehicle's parameter struct, maps or propagators, state (addresses) */
    const int64_t *params, *maps, *state;
    const road_profile_t *road; /* NULL: a smooth, level road */
    double park_x;
    double count_lo, count_hi;  /* wheels on [count_lo, count_hi] are counted */
    double *wheel_x, *wheel_y, *fz, *fy, *fz_static; /* (n_wheels,) outputs */
    int64_t *counts;            /* wheel-steps in the air, wheel-steps counted */
    int64_t n_wheels;
    const double *deck;         /* (4, n_wheels): the deck's w, dw/dt, dw/dx, v per wheel */
    double deck_age;            /* s since the deck values' instant, at the step's start */
    double *deck_seen;          /* (4, n_wheels): the deck values deck_age counts from */
    double log_grid;            /* log of the trucks' speed-grid ratio (truck18_kernel.py) */
    int8_t *stale;              /* (n_slots,): the trucks fleet_step found with stale maps */
    /* per slot: active now, active before the step, stepping (both), the front axle at the
     * last step (the fleet's buffers), and the slots' x, v, y now (the caller's arrays) */
    int8_t *now, *was, *stepping;
    const double *x0, *x, *v, *y;
} fleet_t;

/* Fleet.deck_changed: 1, and the deck copied into deck_seen, if any deck value differs from
 * deck_seen's (compared by !=, as numpy's not_equal: a NaN always differs), else 0 */
int64_t fleet_deck_changed(const fleet_t *f)
{
    int64_t n = 4 * f->n_wheels, i = 0;
    while (i < n && !(f->deck[i] != f->deck_seen[i])) i++;
    if (i == n) return 0;
    for (; i < n; i++) f->deck_seen[i] = f->deck[i];
    return 1;
}

/* the road (elevation m, slope 1) under n contact points */
static void fleet_surface(const fleet_t *f, int n, const double *x, const double *y, double *r,
                          double *drdx)
{
    for (int i = 0; i < n; i++) {
        if (f->road == NULL) {
            r[i] = drdx[i] = 0.0;
        } else {
            road_point(f->road, x[i], y[i], &r[i], &drdx[i]);
        }
    }
}

/* wheel i's deck values (w carried forward over tau s) into w, dwdt, dwdx, dv */
static void fleet_deck(const fleet_t *f, int64_t i, double v, double tau, double *w,
                       double *dwdt, double *dwdx, double *dv)
{
    const double *d = f->deck;
    int64_t n = f->n_wheels;
    *dwdt = d[n + i];
    *dwdx = d[2 * n + i];
    *dv = d[3 * n + i];
    *w = d[i] + (*dwdt + v * *dwdx) * tau;
}

/* The vehicle of slot k with its front axle at x: its inputs there (the road under its wheels,
 * the deck carried forward over tau), and, unless step, its loads: Fleet._inputs and
 * model.contact_forces. */
static int fleet_vehicle(const fleet_t *f, int64_t k, double x, double v, double y, double tau,
                         int step, double *points_x, double *points_y, double *fz, double *fy)
{
    int64_t w0 = f->first_wheel[k];
    if (f->kind[k] == FLEET_QC) {
        const qc_params *p = (const qc_params *)f->params[k];
        qc_state *s = (qc_state *)f->state[k];
        qc_inputs in = {x, v, y, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
        fleet_deck(f, w0, v, tau, &in.deck_w, &in.deck_dwdt, &in.deck_dwdx, &in.deck_v);
        fleet_surface(f, 1, &x, &y, &in.road_r, &in.road_drdx);
        if (step) return qc_step(p, (const qc_maps *)f->maps[k], s, &in, 0.0);
        qc_outputs out;
        if (qc_forces(p, s, &in, 0.0, 0.0, 1, &out)) return 1;
        points_x[0] = out.x;
        points_y[0] = out.y;
        fz[0] = out.fz;
        fy[0] = out.fy;
        return 0;
    }
    const t18_params *p = (const t18_params *)f->params[k];
    t18_state *s = (t18_state *)f->state[k];
    t18_inputs in = {0};
    in.x = x;
    in.v = v;
    in.y = y;
    for (int i = 0; i < 4; i++)
        fleet_deck(f, w0 + i, v, tau, &in.deck_w[i], &in.deck_dwdt[i], &in.deck_dwdx[i],
                   &in.deck_v[i]);
    t18_outputs out;
    t18_forces(p, s, &in, 0.0, 0.0, 0, &out); /* inactive: the contact points only */
    fleet_surface(f, 4, out.x, out.y, in.road_r, in.road_drdx);
    if (step) return t18_step(p, (const t18_prop *)f->maps[k], s, &in, 0.0, 0.0);
    if (t18_forces(p, s, &in, 0.0, 0.0, 1, &out)) return 1;
    for (int i = 0; i < 4; i++) {
        points_x[i] = out.x[i];
        points_y[i] = out.y[i];
        fz[i] = out.fz[i];
        fy[i] = out.fy[i];
    }
    return 0;
}

/* Fleet.step's count of the slots: stepping[k] = now[k] && was[k] (on the road before and
 * after the step); returns how many slots arrive or leave (now[k] != was[k]) */
int64_t fleet_activity(const fleet_t *f)
{
    int64_t changes = 0;
    for (int64_t k = 0; k < f->n_slots; k++) {
        f->stepping[k] = f->now[k] && f->was[k];
        changes += f->now[k] != f->was[k];
    }
    return changes;
}

/* Fleet.step's sub-steps for the slots with stepping[k]: each vehicle from x0[k] to x[k] in
 * n_sub sub-steps of h s (the length its maps or propagators are for); returns 1 + k for the
 * first slot with a bad input, else 0. With check, first: FLEET_STALE, and stale[k] = 1 for
 * each stepping truck whose propagators are not those of step h at speed v[k] (nothing is
 * stepped then). */
int64_t fleet_step(const fleet_t *f, double h, int64_t n_sub, int64_t check)
{
    const int8_t *stepping = f->stepping;
    const double *x0 = f->x0, *x1 = f->x, *v = f->v, *y = f->y;
    int64_t stale = 0;
    for (int64_t k = 0; check && k < f->n_slots; k++) {
        int fits = !stepping[k] || f->kind[k] != FLEET_T18 ||
                   t18_prop_fits((const t18_prop *)f->maps[k], h, v[k],
                                 ((const t18_params *)f->params[k])->v_min, f->log_grid);
        f->stale[k] = !fits;
        stale += !fits;
    }
    if (stale) return FLEET_STALE;
    for (int64_t k = 0; k < f->n_slots; k++) {
        if (!stepping[k]) continue;
        for (int64_t j = 0; j < n_sub; j++) {
            double xj = x0[k] + (x1[k] - x0[k]) * (double)j / (double)n_sub;
            double tau = f->deck_age + (double)j * h;
            if (fleet_vehicle(f, k, xj, v[k], y[k], tau, 1, NULL, NULL, NULL, NULL)) return 1 + k;
        }
    }
    return 0;
}

/* Fleet._write: every wheel's contact point and loads now (the slots active now at x, v, y),
 * the deck carried forward over deck_age; inactive slots parked; the wheel-steps on
 * [count_lo, count_hi] counted if count. */
int64_t fleet_write(const fleet_t *f, int64_t count)
{
    const int8_t *active = f->now;
    const double *x = f->x, *v = f->v, *y = f->y;
    for (int64_t k = 0; k < f->n_slots; k++) {
        int64_t w = f->first_wheel[k];
        int n = f->kind[k] == FLEET_T18 ? 4 : 1;
        if (!active[k]) {
            for (int i = 0; i < n; i++) {
                f->wheel_x[w + i] = f->park_x;
                f->wheel_y[w + i] = f->fz[w + i] = f->fy[w + i] = f->fz_static[w + i] = 0.0;
            }
            continue;
        }
        if (fleet_vehicle(f, k, x[k], v[k], y[k], f->deck_age, 0, f->wheel_x + w,
                          f->wheel_y + w, f->fz + w, f->fy + w))
            return 1 + k;
        for (int i = 0; i < n; i++) {
            f->fz_static[w + i] = f->kind[k] == FLEET_T18
                                      ? ((const t18_params *)f->params[k])->static_load[i]
                                      : ((const qc_params *)f->params[k])->t0;
            double xw = f->wheel_x[w + i];
            if (count && xw >= f->count_lo && xw <= f->count_hi) {
                f->counts[1] += 1;
                f->counts[0] += f->fz[w + i] <= 0.0;
            }
        }
    }
    return 0;
}
