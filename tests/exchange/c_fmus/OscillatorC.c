/* OscillatorC: fmus/examples/Oscillator (same variable names) written again in C, to run the
 * two-mass benchmark with FMUs that contain no Python. It can get and set its state, which the
 * master's fixed-point iteration needs for rollback, and its F_out is a direct feed-through
 * output (it depends on x_in now).
 *
 *   m*x'' + c*x' + (k + kc)*x = F_in + kc*x_in,   F_out = kc*(x - x_in),
 *
 * with F_in and x_in held over a step, integrated by classical Runge-Kutta with sub-steps
 * (the Python one integrates exactly; the two agree to the RK4 error, ~1e-12 here).
 */
#include <math.h>

#define MODEL_GUID "{6f1a3c2e-vbi-oscillator-c-0001}"
#define N_REAL 11
#define N_INTEGER 1
#define N_BOOLEAN 1

enum { M, K, C, KC, X0, V0, F_IN, X_IN, XX, VV, F_OUT };

#include "fmi2_glue.h"

static void model_defaults(Model *m) {
    memset(m, 0, sizeof *m);
    m->r[M] = 1.0;
    m->r[K] = 1.0;
}

static const char *model_initialize(Model *m) {
    static const char *names[] = {"m", "k", "c", "kc"};
    int k;
    for (k = M; k <= KC; k++) {
        if (!isfinite(m->r[k]) || m->r[k] < 0.0 || (k == M && m->r[k] == 0.0)) {
            return model_error(m, "OscillatorC: parameter %s = %g must be finite and >= 0 (m > 0)",
                               names[k], m->r[k]);
        }
    }
    m->r[XX] = m->r[X0];
    m->r[VV] = m->r[V0];
    return NULL;
}

static void model_outputs(Model *m) { m->r[F_OUT] = m->r[KC] * (m->r[XX] - m->r[X_IN]); }

static void rhs(const Model *m, double x, double v, double *dx, double *dv) {
    *dx = v;
    *dv = (m->r[F_IN] + m->r[KC] * m->r[X_IN] - m->r[C] * v - (m->r[K] + m->r[KC]) * x) / m->r[M];
}

static const char *model_step(Model *m, double t, double h) {
    double omega = sqrt((m->r[K] + m->r[KC]) / m->r[M]) + m->r[C] / m->r[M];
    int n = (int)ceil(h * omega / 0.002), j;
    double dt, x = m->r[XX], v = m->r[VV];
    (void)t;
    if (n < 1) n = 1;
    dt = h / n;
    for (j = 0; j < n; j++) {
        double k1x, k1v, k2x, k2v, k3x, k3v, k4x, k4v;
        rhs(m, x, v, &k1x, &k1v);
        rhs(m, x + 0.5 * dt * k1x, v + 0.5 * dt * k1v, &k2x, &k2v);
        rhs(m, x + 0.5 * dt * k2x, v + 0.5 * dt * k2v, &k3x, &k3v);
        rhs(m, x + dt * k3x, v + dt * k3v, &k4x, &k4v);
        x += dt / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
        v += dt / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
    }
    m->r[XX] = x;
    m->r[VV] = v;
    return NULL;
}
