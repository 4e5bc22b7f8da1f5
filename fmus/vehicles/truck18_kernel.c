/* The 18-DOF truck's step of fmus/vehicles/truck18_model.py, compiled: the same equations
 * as Truck18Model.step with method "etd2" (Cox & Matthews' ETD2RK over n sub-steps, the
 * linear part exact through the propagators e^{Ah}, h phi1(Ah), h^2 phi2(Ah)), its force
 * evaluation _forces (radial patch force with pointwise lift-off, tyre.radial_patch_force;
 * Gim lateral and longitudinal forces, tyre.lateral_force / longitudinal_force; suspension)
 * and the adapter's outputs (fmus/vehicles/Truck18.py). The numpy code is the definition and
 * the tests' reference (tests/unit/test_vehicle_kernels.py: equal to round-off, lift-off and
 * friction saturation included).
 *
 * Per-vehicle functions on a parameter struct and a state struct, no globals and no static
 * state, so that a kernel stepping many vehicles of a traffic stream can #include this file
 * and call them vehicle by vehicle:
 *
 *   t18_inputs_ok(in)                                    1 if finite and v >= 0
 *   t18_step(p, prop, s, in, age, x_age)                 one step of prop->dt s; 1 on a bad input
 *   t18_forces(p, s, in, age, x_age, active, out)        contact points, loads, body outputs
 *   t18_prop_fits(prop, dt, v, v_min, log_grid)          1 if prop is for step dt at speed v
 *
 * What stays in Python: the propagators (scipy expm of the model linearised at the speed's
 * 5 % grid point, Truck18Model._propagators) and the number of sub-steps, passed in t18_prop
 * (vehicles with the same parameters, step and speed grid point share one); the S path's
 * random draws, in the state (one path per vehicle); activation (static equilibrium).
 * `age` is how long ago the surface inputs were valid (s; negative: they belong to a later
 * instant, after a rollback), `x_age` the same for x; the inputs are carried over it to first
 * order, as VehicleSlave.current_inputs does. Units SI; DOF order and signs as in
 * truck18_model.py (q: x, y, z, roll, pitch, yaw, x_a1..4, y_a1..4, z_a1..4).
 */
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC optimize("O3") /* vectorise the propagators' products (no fast-math: IEEE sums) */
#endif
#include <math.h>

#define T18_N 18
#define T18_2N 36
#define T18_PI 3.141592653589793 /* numpy.pi */

/* a sparse matrix by rows (CSR): its nonzeros in increasing column order, so that a product
 * adds the same terms in the same order as the dense one (which only adds exact zeros) */
typedef struct {
    int rows;
    const int *ptr;    /* rows + 1: row i's nonzeros are ptr[i] .. ptr[i + 1] - 1 */
    const int *col;    /* their columns */
    const double *val; /* their values */
} t18_csr;

typedef struct {
    int n_patch;              /* points over the patch length */
    const double *xi;         /* n_patch: point positions from the patch centre, m */
    const double *weight;     /* n_patch: cell lengths, m */
    const double *profile;    /* (4, n_patch): static compression profile, m */
    double weight_sum;        /* sum of weight, m (as numpy sums it) */
    double k_len[4], c_len[4];     /* radial stiffness N/m^2 and damping N s/m^2 per length */
    double static_load[4];         /* N */
    double k_ty, c_ty;             /* lateral tyre spring N/m and damper N s/m */
    double c_alpha[4], c_gamma[4]; /* cornering and camber stiffness, N/rad */
    double c_slip[4];              /* longitudinal slip stiffness, N */
    double mu_x, mu_y;             /* friction coefficients */
    double alpha_max, gamma_max;   /* slip and camber angle limits, rad */
    double track[4];               /* track width of each wheel's axle, m */
    double offsets[4];             /* wheel behind the front axle, m */
    double lateral[4];             /* wheel left of the lane centre, m */
    double v_min;                  /* slips are computed as at v_min below it, m/s */
    t18_csr k_susp, c_susp;        /* 18 x 18 suspension stiffness and damping */
    t18_csr mass_inv;              /* 18 x 18 */
    t18_csr mass_inv_tyres;        /* 18 x 12: its columns 6..17, where the tyre forces act */
    t18_csr susp_map;              /* 4 x 18: vertical suspension extensions of q */
} t18_params;

typedef struct {
    double dt, h; /* communication step and sub-step (dt / n), s */
    int n;        /* sub-steps */
    /* D (18 x 36): the suspension's -M^-1 [K, C] less the lower half of A, i.e. what the
     * tyres' linearisation puts in A; N's rows before first_row are exactly zero */
    t18_csr remainder_map;
    int first_row;
    /* 36 x 36 by columns (column k at phi + 36 k): e^{Ah}, h phi1(Ah), h^2 phi2(Ah) */
    const double *phi0, *phi1, *phi2;
    /* the speed grid point they are for (Truck18Kernel.grid_key: the octave's lower end and
     * the grid index); key_index -1: none (v lay on a rounding boundary) */
    double key_v_low;
    long key_index;
} t18_prop;

typedef struct {
    double q[T18_N], qd[T18_N];
    double deck_v_prev[4]; /* the deck's lateral displacement at the last step, m */
    double deck_vdot[4];   /* its rate by backward difference, m/s */
    double has_prev;       /* 1 when deck_v_prev is known (since activation) */
    double s_amplitude, s_wavelength, s_phase; /* the vehicle's S path (m, m, rad) */
} t18_state;

typedef struct {
    double x, v, y; /* front axle position (m), speed (m/s), lane centre (m) */
    double road_r[4], road_drdx[4];
    double deck_w[4], deck_dwdt[4], deck_dwdx[4], deck_v[4];
} t18_inputs;

typedef struct {
    double x[4], y[4];            /* contact points, m */
    double fz[4], fy[4], fx[4];   /* loads on the deck, N (fz + down) */
    double body_z, body_y, body_roll, body_pitch, body_yaw; /* q[2], q[1], q[3..5] */
    double body_az, body_ay;      /* body accelerations, m/s^2 */
    double s_amplitude, s_wavelength, s_phase;
    double susp_ext[4];           /* vertical suspension extensions, m */
    double contact[4];            /* fraction of each patch in contact */
} t18_outputs;

/* Truck18Model._context: the inputs of one step, held to first order in tau */
typedef struct {
    double u0[4], udot[4], slope[4], yg0[4], ygdot[4], ybdot[4], inv_v;
} t18_ctx;

int t18_inputs_ok(const t18_inputs *in)
{
    const double *a = &in->x;
    for (int i = 0; i < 27; i++)
        if (!isfinite(a[i])) return 0;
    return in->v >= 0.0;
}

static double t18_sign(double x) { return (x > 0.0) - (x < 0.0); }
static double t18_clip(double x, double lo, double hi)
{
    x = x > lo ? x : lo; /* np.minimum(np.maximum(x, lo), hi) */
    return x < hi ? x : hi;
}

/* out = m[:, col0 : col0 + cols] @ x for a matrix of ``rows`` rows stored by columns (column
 * k at m + k * rows): one column at a time over all rows, so that the compiler keeps several
 * rows' sums in a vector register; each row's sum still adds its terms in column order. */
static void t18_matvec(const double *restrict m, int rows, int cols, int col0,
                       const double *restrict x, double *restrict out)
{
    for (int i = 0; i < rows; i++) out[i] = 0.0;
    for (int k = 0; k < cols; k++) {
        const double *restrict column = m + (long)(col0 + k) * rows;
        double xk = x[k];
        for (int i = 0; i < rows; i++) out[i] += column[i] * xk;
    }
}

/* out = m @ x for a CSR matrix */
static void t18_csr_mv(const t18_csr *m, const double *x, double *out)
{
    for (int i = 0; i < m->rows; i++) {
        double s = 0.0;
        for (int k = m->ptr[i]; k < m->ptr[i + 1]; k++) s += m->val[k] * x[m->col[k]];
        out[i] = s;
    }
}

/* Truck18Model.s_path: lateral offset (m) and its rate (m/s) at road position x */
static void t18_s_path(const t18_state *s, double x, double v, double *y, double *ydot)
{
    double k = 2.0 * T18_PI / s->s_wavelength;
    double arg = k * x + s->s_phase;
    *y = s->s_amplitude * sin(arg);
    *ydot = s->s_amplitude * k * v * cos(arg);
}

static void t18_context(const t18_params *p, const t18_state *s, const t18_inputs *in,
                        double age, double x_age, t18_ctx *c)
{
    double v = in->v, x = in->x + v * x_age;
    for (int i = 0; i < 4; i++) {
        double r = in->road_r[i] + v * in->road_drdx[i] * age;
        double w = in->deck_w[i] + (in->deck_dwdt[i] + v * in->deck_dwdx[i]) * age;
        double slope = in->road_drdx[i] + in->deck_dwdx[i];
        double yp, ypd;
        t18_s_path(s, x - p->offsets[i], v, &yp, &ypd);
        c->u0[i] = r + w;
        c->udot[i] = v * slope + in->deck_dwdt[i];
        c->slope[i] = slope;
        c->yg0[i] = in->deck_v[i] + yp;
        c->ygdot[i] = s->deck_vdot[i] + ypd;
        c->ybdot[i] = s->deck_vdot[i];
    }
    c->inv_v = 1.0 / (v > p->v_min ? v : p->v_min);
}

/* tyre.gim_force */
static double t18_gim(double stiffness, double slip, double capacity)
{
    double cs = stiffness * slip;
    double ln = t18_clip(1.0 - cs / (3.0 * (capacity > 1e-300 ? capacity : 1e-300)), 0.0, 1.0);
    double ln2 = ln * ln;
    return cs * ln2 + capacity * (1.0 - 3.0 * ln2 + 2.0 * ln2 * ln);
}

/* Truck18Model._forces at tau, its tyre part: the tyre forces on the ground fz, fy, fx with
 * the patch contact fractions (4 each) */
static void t18_tyres(const t18_params *p, const double *q, const double *qd, const t18_ctx *c,
                      double tau, double *fz, double *fy, double *fx, double *contact)
{
    const int left[4] = {0, 0, 2, 2}, right[4] = {1, 1, 3, 3};
    const int n = p->n_patch;
    double u[4], rel[4];
    for (int i = 0; i < 4; i++) {
        u[i] = c->u0[i] + c->udot[i] * tau;
        rel[i] = q[14 + i] - u[i];
    }
    for (int i = 0; i < 4; i++) {
        /* tyre.radial_patch_force */
        double compression = u[i] - q[14 + i], rate = c->udot[i] - qd[14 + i];
        double force = 0.0, touching = 0.0;
        const double *profile = p->profile + (long)i * n;
        for (int j = 0; j < n; j++) {
            /* the radial deformation U = vertical / cos(theta) and its force per length
             * (k U + c U') cos(theta): cos(theta) > 0 cancels, from the test U > 0 too */
            double vertical = profile[j] + compression + c->slope[i] * p->xi[j];
            double density = p->k_len[i] * vertical + p->c_len[i] * rate;
            if (vertical > 0.0) {
                force += (density > 0.0 ? density : 0.0) * p->weight[j];
                touching += p->weight[j];
            }
        }
        fz[i] = force;
        contact[i] = touching / p->weight_sum;
    }
    for (int i = 0; i < 4; i++) {
        /* the lateral tyre spring (eq. 4d) and the Gim slip and camber forces */
        double stretch = q[10 + i] - (c->yg0[i] + c->ygdot[i] * tau);
        double spring = -contact[i] * (p->k_ty * stretch + p->c_ty * (qd[10 + i] - c->ygdot[i]));
        double alpha = atan((qd[10 + i] - c->ybdot[i]) * c->inv_v) - q[5];
        double camber = (rel[left[i]] - rel[right[i]]) / p->track[i];
        double a = t18_clip(alpha, -p->alpha_max, p->alpha_max);
        double g = t18_clip(camber, -p->gamma_max, p->gamma_max);
        double capacity = p->mu_y * fz[i];
        double f_gamma = p->c_gamma[i] * fabs(sin(g));
        f_gamma = f_gamma < capacity ? f_gamma : capacity;
        double f_alpha = t18_gim(p->c_alpha[i], fabs(tan(a)), capacity - f_gamma);
        fy[i] = spring + -(t18_sign(a) * f_alpha + t18_sign(g) * f_gamma);
        double slip = qd[6 + i] * c->inv_v;
        fx[i] = -t18_sign(slip) * t18_gim(p->c_slip[i], fabs(slip), p->mu_x * fz[i]);
    }
}

/* the tyre forces as generalised forces on DOFs 6..17 (x_a, y_a, z_a), static loads off */
static void t18_tyre_dofs(const t18_params *p, const double *fz, const double *fy,
                          const double *fx, double *t)
{
    for (int i = 0; i < 4; i++) {
        t[i] = fx[i];
        t[4 + i] = fy[i];
        t[8 + i] = fz[i] - p->static_load[i];
    }
}

/* Truck18Model._forces at tau, whole: the generalised force f (18) and the tyre forces */
static void t18_eval(const t18_params *p, const double *q, const double *qd, const t18_ctx *c,
                     double tau, double *f, double *fz, double *fy, double *fx,
                     double *contact)
{
    double kq[T18_N], cqd[T18_N], t[12];
    t18_tyres(p, q, qd, c, tau, fz, fy, fx, contact);
    t18_tyre_dofs(p, fz, fy, fx, t);
    t18_csr_mv(&p->k_susp, q, kq);
    t18_csr_mv(&p->c_susp, qd, cqd);
    for (int i = 0; i < T18_N; i++) f[i] = -kq[i] - cqd[i];
    for (int i = 0; i < 12; i++) f[6 + i] += t[i];
}

/* the lower half of N(y, tau) = y' - A y (the upper half, q' - q', is exactly zero). The
 * suspension is linear, so that M^-1 f - A y (truck18_model.py) is D y + M^-1 t, with t the
 * tyre forces on DOFs 6..17: the same to round-off, in far fewer products (56 instead of
 * 458 for the default truck: D holds only the tyres' 40 terms). */
static void t18_remainder(const t18_params *p, const t18_prop *prop, const double *y,
                          const t18_ctx *c, double tau, double *out)
{
    double fz[4], fy[4], fx[4], contact[4], t[12], dy[T18_N], mt[T18_N];
    t18_tyres(p, y, y + T18_N, c, tau, fz, fy, fx, contact);
    t18_tyre_dofs(p, fz, fy, fx, t);
    t18_csr_mv(&prop->remainder_map, y, dy);
    t18_csr_mv(&p->mass_inv_tyres, t, mt);
    for (int i = 0; i < T18_N; i++) out[i] = dy[i] + mt[i];
}

int t18_step(const t18_params *p, const t18_prop *prop, t18_state *s, const t18_inputs *in,
             double age, double x_age)
{
    if (!t18_inputs_ok(in)) return 1; /* nothing changed */
    t18_ctx c;
    t18_context(p, s, in, age, x_age, &c);
    const double h = prop->h;
    const int r0 = prop->first_row; /* N is zero above it: the phi columns there add zeros */
    double y[T18_2N], mid[T18_2N], n0[T18_N], n1[T18_N], tmp[T18_2N];
    for (int i = 0; i < T18_N; i++) {
        y[i] = s->q[i];
        y[T18_N + i] = s->qd[i];
    }
    double tau = 0.0;
    for (int k = 0; k < prop->n; k++) {
        /* a = e^{Ah} y + h phi1 N(y, 0);  y+ = a + h phi2 (N(a, h) - N(y, 0)) / h */
        t18_remainder(p, prop, y, &c, tau, n0);
        t18_matvec(prop->phi0, T18_2N, T18_2N, 0, y, mid);
        t18_matvec(prop->phi1, T18_2N, T18_N - r0, T18_N + r0, n0 + r0, tmp);
        for (int i = 0; i < T18_2N; i++) mid[i] += tmp[i];
        t18_remainder(p, prop, mid, &c, tau + h, n1);
        for (int i = 0; i < T18_N; i++) n1[i] -= n0[i];
        t18_matvec(prop->phi2, T18_2N, T18_N - r0, T18_N + r0, n1 + r0, tmp);
        for (int i = 0; i < T18_2N; i++) y[i] = mid[i] + tmp[i] / h;
        tau += h;
    }
    for (int i = 0; i < T18_N; i++) {
        s->q[i] = y[i];
        s->qd[i] = y[T18_N + i];
    }
    /* the deck's lateral velocity for the next step, by backward difference */
    for (int i = 0; i < 4; i++) {
        if (s->has_prev) s->deck_vdot[i] = (in->deck_v[i] - s->deck_v_prev[i]) / prop->dt;
        s->deck_v_prev[i] = in->deck_v[i];
    }
    s->has_prev = 1.0;
    return 0;
}

/* Truck18Kernel.grid_key in C, the same float math (libm's log2 and log, as Python's math):
 * 1 and the octave's lower end and grid index of speed v (m/s), or 0 when v is not finite or
 * lies within 1e-9 (relative) of a rounding boundary (Python then decides). */
int t18_grid_key(double v, double v_min, double log_grid, double *v_low, long *index)
{
    if (!isfinite(v)) return 0;
    double octave = log2(v > 1e-9 ? v : 1e-9);
    double grid = log((v > v_min ? v : v_min) / v_min) / log_grid;
    double low = floor(octave), at = floor(grid + 0.5);
    double margin = fmin(fmin(octave - low, low + 1 - octave), fabs(grid + 0.5 - at));
    if (margin < 1e-9 * (1 + fabs(grid))) return 0;
    double power = ldexp(1.0, (int)low);
    *v_low = v_min > power ? v_min : power;
    *index = (long)at;
    return 1;
}

/* 1 if the propagators in prop are those of step dt at speed v (Truck18Kernel.use would only
 * note v), else 0 (Python must point prop at others first) */
int t18_prop_fits(const t18_prop *prop, double dt, double v, double v_min, double log_grid)
{
    double v_low;
    long index;
    if (prop->dt != dt || !t18_grid_key(v, v_min, log_grid, &v_low, &index)) return 0;
    return prop->key_v_low == v_low && prop->key_index == index; /* index >= 0: never -1 */
}

int t18_forces(const t18_params *p, const t18_state *s, const t18_inputs *in, double age,
               double x_age, int active, t18_outputs *out)
{
    if (active && !t18_inputs_ok(in)) return 1;
    double v = in->v, x = in->x + v * x_age;
    for (int i = 0; i < 4; i++) {
        double xw = x - p->offsets[i], yp, ypd;
        t18_s_path(s, xw, v, &yp, &ypd);
        out->x[i] = xw + s->q[6 + i];
        out->y[i] = in->y + p->lateral[i] + yp;
    }
    double acc[T18_N] = {0.0};
    if (active) {
        t18_ctx c;
        double f[T18_N], fy[4], fx[4];
        t18_context(p, s, in, age, x_age, &c);
        t18_eval(p, s->q, s->qd, &c, 0.0, f, out->fz, fy, fx, out->contact);
        t18_csr_mv(&p->mass_inv, f, acc);
        for (int i = 0; i < 4; i++) {
            out->fy[i] = -fy[i];
            out->fx[i] = -fx[i];
        }
    } else {
        for (int i = 0; i < 4; i++) out->fz[i] = out->fy[i] = out->fx[i] = out->contact[i] = 0.0;
    }
    out->body_z = s->q[2];
    out->body_y = s->q[1];
    out->body_roll = s->q[3];
    out->body_pitch = s->q[4];
    out->body_yaw = s->q[5];
    out->body_az = acc[2];
    out->body_ay = acc[1];
    out->s_amplitude = s->s_amplitude;
    out->s_wavelength = s->s_wavelength;
    out->s_phase = s->s_phase;
    t18_csr_mv(&p->susp_map, s->q, out->susp_ext);
    return 0;
}

/* One adapter's bound vehicle: what Truck18.py passes in a single pointer per call. */
typedef struct {
    const t18_params *params;
    const t18_prop *prop;
    t18_state *state;
    const t18_inputs *inputs;
    t18_outputs *outputs;
    double age, x_age;
    int active;
} t18_call;

int t18_call_step(const t18_call *c)
{
    return t18_step(c->params, c->prop, c->state, c->inputs, c->age, c->x_age);
}

int t18_call_forces(const t18_call *c)
{
    return t18_forces(c->params, c->state, c->inputs, c->age, c->x_age, c->active, c->outputs);
}
