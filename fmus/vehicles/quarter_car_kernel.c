/* The quarter-car step of fmus/vehicles/quarter_car.py, compiled: the same arithmetic as
 * QuarterCarModel.integrate (exact propagation in each contact mode, the lift-off / landing
 * bisection on the grid of dt/2^30), the tyre force of contact_forces and the adapter's
 * outputs (fmus/vehicles/QuarterCar.py). The numpy code is the definition and the tests'
 * reference (tests/unit/test_vehicle_kernels.py: equal to round-off, lift-off included).
 *
 * Per-vehicle functions on a parameter struct and a state struct, no globals and no static
 * state, so that a kernel stepping many vehicles of a traffic stream can #include this file
 * and call them vehicle by vehicle:
 *
 *   qc_inputs_ok(in)                               1 if every input is finite and v >= 0
 *   qc_step(p, maps, s, in, age)                   one step of maps->dt s; 1 on a bad input
 *   qc_forces(p, s, in, age, x_age, active, out)   contact point, loads, body outputs
 *
 * The matrix exponentials stay in Python (scipy expm, QuarterCarModel.maps, once per step
 * size): qc_maps points at them; vehicles with the same parameters and step share them.
 * `age` is how long ago the surface inputs were valid (s; negative: they belong to a later
 * instant, after a rollback), `x_age` the same for the position x (never negative); the
 * inputs are carried over it to first order, as VehicleSlave.current_inputs does.
 * Units SI, signs as in quarter_car.py (z up, Fz > 0 pushes the deck down).
 */
#include <math.h>

#define QC_LEVELS 30
#define QC_GRID (1L << QC_LEVELS)

typedef struct {
    double ms, mu; /* sprung and unsprung mass, kg */
    double ks, cs; /* suspension stiffness N/m, damping N s/m */
    double kt, ct; /* tyre stiffness N/m, damping N s/m */
    double t0;     /* static tyre load (ms + mu) g, N */
} qc_params;

typedef struct {
    double dt;          /* the step the maps are for, s */
    const double *maps; /* (2, QC_LEVELS + 1, 4, 7): mode 0 in the air, 1 on the road; row
                           block [mode][j] maps [y, u, du/dt, 1] over dt / 2^j */
} qc_maps;

typedef struct {
    double y[4]; /* z_s, z_u (m, + up, from static equilibrium), their rates (m/s) */
} qc_state;

typedef struct {
    double x, v, y;           /* front axle position (m), speed (m/s), lane centre (m) */
    double road_r, road_drdx; /* road under the wheel: elevation (m), slope (1) */
    double deck_w, deck_dwdt, deck_dwdx, deck_v; /* deck: w (m), dw/dt (m/s), dw/dx, v (m) */
} qc_inputs;

typedef struct {
    double x, y;              /* contact point, m */
    double fz, fy, fx;        /* loads on the deck, N (fz + down) */
    double body_z, body_az;   /* body displacement (m) and acceleration (m/s^2), + up */
    double susp_ext;          /* z_s - z_u, m */
    double tyre_comp;         /* T0/kt + u - z_u, m (< 0: wheel in the air) */
} qc_outputs;

int qc_inputs_ok(const qc_inputs *in)
{
    const double *a = &in->x;
    for (int i = 0; i < 9; i++)
        if (!isfinite(a[i])) return 0;
    return in->v >= 0.0;
}

/* Surface height u (m) under the wheel and its rate du/dt (m/s), the inputs carried over
 * `age` s: contact.VehicleInputs.surface of VehicleSlave.current_inputs. */
static void qc_surface(const qc_inputs *in, double age, double *u, double *udot)
{
    double v = in->v;
    double r = in->road_r + v * in->road_drdx * age;
    double w = in->deck_w + (in->deck_dwdt + v * in->deck_dwdx) * age;
    *u = r + w;
    *udot = v * (in->road_drdx + in->deck_dwdx) + in->deck_dwdt;
}

/* QuarterCarModel._in_contact: the tyre compressed and its force compressive */
static int qc_mode(const qc_params *p, const double y[4], double u, double udot)
{
    double compression = p->t0 / p->kt + u - y[1];
    double force = p->t0 + p->kt * (u - y[1]) + p->ct * (udot - y[3]);
    return compression > 0.0 && force > 0.0;
}

/* out = map @ [y, u, udot, 1] (out may alias y) */
static void qc_apply(const double *map, const double y[4], double u, double udot,
                     double out[4])
{
    const double a[7] = {y[0], y[1], y[2], y[3], u, udot, 1.0};
    double r[4];
    for (int i = 0; i < 4; i++) {
        double s = 0.0;
        for (int k = 0; k < 7; k++) s += map[7 * i + k] * a[k];
        r[i] = s;
    }
    for (int i = 0; i < 4; i++) out[i] = r[i];
}

static const double *qc_map(const qc_maps *m, int mode, int level)
{
    return m->maps + (mode * (QC_LEVELS + 1) + level) * 28;
}

/* QuarterCarModel._advance: count grid units on from grid instant start, in one mode */
static void qc_advance(const qc_maps *m, const double y[4], double u0, double udot,
                       int mode, long start, long count, double unit, double out[4])
{
    if (count == QC_GRID) {
        qc_apply(qc_map(m, mode, 0), y, u0, udot, out);
        return;
    }
    double z[4] = {y[0], y[1], y[2], y[3]};
    for (int j = 1; j <= QC_LEVELS; j++) {
        long size = QC_GRID >> j;
        if (count & size) {
            qc_apply(qc_map(m, mode, j), z, u0 + udot * ((double)start * unit), udot, z);
            start += size;
        }
    }
    for (int i = 0; i < 4; i++) out[i] = z[i];
}

/* QuarterCarModel.integrate: y over m->dt s on the surface u0 + udot tau */
static void qc_integrate(const qc_params *p, const qc_maps *m, double y[4], double u0,
                         double udot)
{
    double dt = m->dt, unit = dt / (double)QC_GRID;
    long done = 0;
    int mode = qc_mode(p, y, u0, udot);
    for (int switches = 0; switches < 9; switches++) {
        double end[4];
        qc_advance(m, y, u0, udot, mode, done, QC_GRID - done, unit, end);
        if (switches == 8 || qc_mode(p, end, u0 + udot * dt, udot) == mode) {
            for (int i = 0; i < 4; i++) y[i] = end[i];
            return;
        }
        for (int j = 1; j <= QC_LEVELS; j++) {
            long size = QC_GRID >> j;
            if (done + size < QC_GRID) {
                double trial[4];
                qc_apply(qc_map(m, mode, j), y, u0 + udot * ((double)done * unit), udot, trial);
                if (qc_mode(p, trial, u0 + udot * ((double)(done + size) * unit), udot) == mode) {
                    for (int i = 0; i < 4; i++) y[i] = trial[i];
                    done += size;
                }
            }
        }
        qc_apply(qc_map(m, mode, QC_LEVELS), y, u0 + udot * ((double)done * unit), udot, y);
        done += 1;
        mode = 1 - mode;
    }
}

int qc_step(const qc_params *p, const qc_maps *m, qc_state *s, const qc_inputs *in,
            double age)
{
    if (!qc_inputs_ok(in)) return 1; /* nothing changed */
    double u, udot;
    qc_surface(in, age, &u, &udot);
    qc_integrate(p, m, s->y, u, udot);
    return 0;
}

int qc_forces(const qc_params *p, const qc_state *s, const qc_inputs *in, double age,
              double x_age, int active, qc_outputs *out)
{
    if (active && !qc_inputs_ok(in)) return 1;
    const double *y = s->y;
    double u, udot;
    qc_surface(in, age, &u, &udot);
    out->x = in->x + in->v * x_age;
    out->y = in->y;
    out->fz = 0.0;
    if (active) {
        double compression = p->t0 / p->kt + u - y[1];
        double force = p->t0 + p->kt * (u - y[1]) + p->ct * (udot - y[3]);
        out->fz = (compression > 0.0 && force > 0.0) ? force : 0.0;
    }
    out->fy = 0.0;
    out->fx = 0.0;
    out->body_z = y[0];
    out->body_az = (-p->ks * (y[0] - y[1]) - p->cs * (y[2] - y[3])) / p->ms;
    out->susp_ext = y[0] - y[1];
    out->tyre_comp = active ? p->t0 / p->kt + u - y[1] : p->t0 / p->kt;
    return 0;
}

/* One adapter's bound vehicle: what QuarterCar.py passes in a single pointer per call. */
typedef struct {
    const qc_params *params;
    const qc_maps *maps;
    qc_state *state;
    const qc_inputs *inputs;
    qc_outputs *outputs;
    double age, x_age;
    int active;
} qc_call;

int qc_call_step(const qc_call *c)
{
    return qc_step(c->params, c->maps, c->state, c->inputs, c->age);
}

int qc_call_forces(const qc_call *c)
{
    return qc_forces(c->params, c->state, c->inputs, c->age, c->x_age, c->active, c->outputs);
}
