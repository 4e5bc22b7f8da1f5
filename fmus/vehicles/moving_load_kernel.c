/* The moving constant axle loads of fmus/vehicles/moving_load.py, compiled: the adapter's
 * outputs of MovingLoadModel.contact_points and contact_forces (fmus/vehicles/MovingLoad.py)
 * and the input check of a step, in one C call each. Nothing evolves; the numpy code is the
 * definition and the tests' reference (tests/unit/test_vehicle_kernels.py).
 *
 * Per-vehicle functions on a parameter struct, no globals and no static state, so that a
 * kernel stepping many vehicles of a traffic stream can #include this file:
 *
 *   ml_inputs_ok(p, in)                     1 if every input is finite and v >= 0
 *   ml_forces(p, in, x_age, active, out)    axle positions and loads
 *
 * Inputs `in`: x, v, y, then per axle road_r, road_drdx, deck_w, deck_dwdt, deck_dwdx,
 * deck_v (n values each; the surface does not change a moving force, it is only checked).
 * Outputs `out`: per axle x, y, Fz, Fy, Fx (n each), then the total load. Units SI.
 */
#include <math.h>

typedef struct {
    int n;                 /* axles */
    const double *loads;   /* n: axle loads P_i, N (+ down) */
    const double *offsets; /* n: axle behind the front axle, m */
} ml_params;

int ml_inputs_ok(const ml_params *p, const double *in)
{
    for (int i = 0; i < 3 + 6 * p->n; i++)
        if (!isfinite(in[i])) return 0;
    return in[1] >= 0.0;
}

int ml_forces(const ml_params *p, const double *in, double x_age, int active, double *out)
{
    if (active && !ml_inputs_ok(p, in)) return 1;
    const int n = p->n;
    double x = in[0] + in[1] * x_age, total = 0.0;
    for (int i = 0; i < n; i++) {
        out[i] = x - p->offsets[i];
        out[n + i] = in[2];
        out[2 * n + i] = active ? p->loads[i] : 0.0;
        out[3 * n + i] = 0.0;
        out[4 * n + i] = 0.0;
        total += out[2 * n + i];
    }
    out[5 * n] = total;
    return 0;
}

/* One adapter's bound vehicle (the layout of qc_call and t18_call; no maps, no state). */
typedef struct {
    const ml_params *params;
    const void *maps;
    void *state;
    const double *inputs;
    double *outputs;
    double age, x_age;
    int active;
} ml_call;

int ml_call_step(const ml_call *c)
{
    return !ml_inputs_ok(c->params, c->inputs); /* a step only checks: nothing evolves */
}

int ml_call_forces(const ml_call *c)
{
    return ml_forces(c->params, c->inputs, c->x_age, c->active, c->outputs);
}
