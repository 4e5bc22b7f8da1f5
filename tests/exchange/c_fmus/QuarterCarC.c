/* QuarterCarC: the quarter car of fmus/vehicles/quarter_car.py written again in C, as a
 * Modelica or Simulink user would export it, to check that a foreign vehicle FMU can replace
 * ours in an SSP system.
 *
 * Same equations (docs/conventions.md signs: z up, Fz = load on the deck, + down), a different
 * integrator: classical Runge-Kutta with sub-steps instead of the exact matrix exponential, and
 * tyre lift-off handled by clipping the tyre force in the right-hand side instead of locating
 * the switch. With the contact surface u = road_r + deck_w rising at
 * du/dt = v*(road_drdx + deck_dwdx) + deck_dwdt, held to first order over a step,
 *
 *   T      = max(0, T0 + kt*(u - zu) + ct*(du/dt - zu'))   while the tyre is compressed,
 *   ms*zs'' = -ks*(zs - zu) - cs*(zs' - zu'),
 *   mu*zu'' =  ks*(zs - zu) + cs*(zs' - zu') + T - T0,       T0 = (ms + mu)*g,
 *
 * with zs, zu measured from the static equilibrium on a level surface. On activation (the first
 * time the FMU sees active = true, at initialisation, at an output request or at a step) the car
 * starts on its quasi-static path: zs = zu = u, zs' = zu' = du/dt (no start-up transient).
 */
#include <math.h>

#define MODEL_GUID "{6f1a3c2e-vbi-quartercar-c-0001}"
#define N_REAL 25
#define N_INTEGER 1
#define N_BOOLEAN 1

enum {
    X, V, Y, ROAD_R, ROAD_DRDX, DECK_W, DECK_DWDT, DECK_DWDX, DECK_V, /* inputs */
    W_X, W_Y, FZ, FY, FX,                                         /* outputs */
    MS, MU, KS, CS, KT, CT, G,                                    /* parameters */
    ZS, ZU, DZS, DZU                                              /* state (locals) */
};
enum { ACTIVE };

#define MODEL_MESSAGE_SIZE 256
#define MODEL_FIELDS int was_active;

#include "fmi2_glue.h"

static void model_defaults(Model *m) {
    memset(m, 0, sizeof *m);
    /* the paper's sedan (table 4), as QuarterCarParams' defaults */
    m->r[MS] = 1460.0;
    m->r[MU] = 151.0;
    m->r[KS] = 434920.0;
    m->r[CS] = 5820.0;
    m->r[KT] = 702000.0;
    m->r[CT] = 0.0;
    m->r[G] = 9.81;
}

static void surface(const Model *m, double *u, double *udot) {
    *u = m->r[ROAD_R] + m->r[DECK_W];
    *udot = m->r[V] * (m->r[ROAD_DRDX] + m->r[DECK_DWDX]) + m->r[DECK_DWDT];
}

static double tyre_force(const Model *m, const double y[4], double u, double udot) {
    double t0 = (m->r[MS] + m->r[MU]) * m->r[G];
    double compression = t0 / m->r[KT] + u - y[1];
    double force = t0 + m->r[KT] * (u - y[1]) + m->r[CT] * (udot - y[3]);
    return (compression > 0.0 && force > 0.0) ? force : 0.0;
}

static void activate(Model *m) {
    double u, udot;
    surface(m, &u, &udot);
    m->r[ZS] = m->r[ZU] = u;
    m->r[DZS] = m->r[DZU] = udot;
    m->was_active = 1;
}

static const char *check_parameters(Model *m) {
    static const char *names[] = {"ms", "mu", "ks", "cs", "kt", "ct", "g"};
    int k;
    for (k = MS; k <= G; k++) {
        double value = m->r[k];
        int may_be_zero = (k == CS || k == CT);
        if (!isfinite(value) || value < 0.0 || (!may_be_zero && value == 0.0)) {
            return model_error(m, "QuarterCarC: parameter %s = %g must be finite and %s",
                               names[k - MS], value, may_be_zero ? ">= 0" : "> 0");
        }
    }
    return NULL;
}

static const char *model_initialize(Model *m) {
    const char *error = check_parameters(m);
    if (error) return error;
    if (m->b[ACTIVE]) activate(m);
    return NULL;
}

static void model_outputs(Model *m) {
    double u, udot;
    m->r[W_X] = m->r[X]; /* one wheel, at the front-axle position */
    m->r[W_Y] = m->r[Y];
    m->r[FY] = 0.0;
    m->r[FX] = 0.0;
    if (!m->b[ACTIVE]) {
        m->r[FZ] = 0.0;
        return;
    }
    /* a car put on the road sits on it in equilibrium from that moment: even before a step */
    if (!m->was_active) activate(m);
    surface(m, &u, &udot);
    m->r[FZ] = tyre_force(m, &m->r[ZS], u, udot);
}

static void rhs(const Model *m, const double y[4], double u, double udot, double dy[4]) {
    double t0 = (m->r[MS] + m->r[MU]) * m->r[G];
    double suspension = m->r[KS] * (y[0] - y[1]) + m->r[CS] * (y[2] - y[3]);
    dy[0] = y[2];
    dy[1] = y[3];
    dy[2] = -suspension / m->r[MS];
    dy[3] = (suspension + tyre_force(m, y, u, udot) - t0) / m->r[MU];
}

static const char *model_step(Model *m, double t, double h) {
    static const char *inputs[] = {"x", "v", "y", "wheel[1].road_r", "wheel[1].road_drdx",
                                   "wheel[1].deck_w", "wheel[1].deck_dwdt",
                                   "wheel[1].deck_dwdx", "wheel[1].deck_v"};
    double u0, udot, omega, dt, *y = &m->r[ZS];
    int k, n, j;
    (void)t;
    for (k = X; k <= DECK_V; k++) {
        if (!isfinite(m->r[k])) {
            return model_error(m, "QuarterCarC: input %s = %g is not finite", inputs[k], m->r[k]);
        }
    }
    if (m->r[V] < 0.0) {
        return model_error(m, "QuarterCarC: input v = %g m/s must be >= 0", m->r[V]);
    }
    if (!m->b[ACTIVE]) {
        m->was_active = 0;
        y[0] = y[1] = y[2] = y[3] = 0.0;
        return NULL;
    }
    if (!m->was_active) activate(m);
    surface(m, &u0, &udot);
    /* sub-steps short against the fastest mode keep RK4's error far below the test tolerance */
    omega = sqrt((m->r[KS] + m->r[KT]) / m->r[MU] + m->r[KS] / m->r[MS]) +
            (m->r[CS] + m->r[CT]) / m->r[MU];
    n = (int)ceil(h * omega / 0.02);
    if (n < 1) n = 1;
    dt = h / n;
    for (j = 0; j < n; j++) {
        double tau = j * dt, k1[4], k2[4], k3[4], k4[4], tmp[4];
        int q;
        rhs(m, y, u0 + udot * tau, udot, k1);
        for (q = 0; q < 4; q++) tmp[q] = y[q] + 0.5 * dt * k1[q];
        rhs(m, tmp, u0 + udot * (tau + 0.5 * dt), udot, k2);
        for (q = 0; q < 4; q++) tmp[q] = y[q] + 0.5 * dt * k2[q];
        rhs(m, tmp, u0 + udot * (tau + 0.5 * dt), udot, k3);
        for (q = 0; q < 4; q++) tmp[q] = y[q] + dt * k3[q];
        rhs(m, tmp, u0 + udot * (tau + dt), udot, k4);
        for (q = 0; q < 4; q++) y[q] += dt / 6.0 * (k1[q] + 2.0 * k2[q] + 2.0 * k3[q] + k4[q]);
    }
    return NULL;
}
