/* The bridge step of fmus/bridge/model.py, compiled: the same arithmetic as
 * BridgeModel.advance and BridgeModel.read (their numpy code is the definition and the tests'
 * reference; tests/unit/test_bridge_kernel.py checks the two agree to round-off).
 *
 * Everything is owned by Python (numpy arrays of fmus/bridge/reduced.py and of the model's
 * state); bridge_t only points at them. Shapes, row-major:
 *   phi_v (n_elem, 6, n_modes), phi_l (n_elem, 4, n_modes): modes on an element's vertical
 *     DOFs (w, theta_y, theta_x at both nodes) and lateral DOFs (v, theta_z);
 *   flex_v (3 n_nodes)^2, flex_l (2 n_nodes)^2: static flexibility of the two DOF groups;
 *   mid_* (n_spans, .), reaction_* (n_z, .): span mid-points and vertical supports;
 *   loads (4, cap): x, y, Fz, Fy rows of the point loads.
 * Units are SI throughout; signs as in model.py (Fz > 0 pushes the deck down).
 */
#include <math.h>
#include <string.h>

typedef struct {
    int n_nodes, n_modes, n_spans, n_z;
    int correction;       /* add the mode-acceleration static correction */
    int has_flex;         /* FE model: exact statics from flex_*, else the modal sum */
    const double *node_x, *omega2, *damping;
    const double *phi_v, *phi_l, *flex_v, *flex_l;
    /* the same flexibilities as banded Cholesky factors (LAPACK upper storage) of each
     * group's free-DOF stiffness; free_*: row of a group DOF there, -1 if restrained */
    int kd_v, kd_l, n_free_v, n_free_l;
    const double *band_v, *band_l;
    const long *free_v, *free_l;
    const double *mid_phi_w, *mid_phi_v, *mid_static_w, *mid_static_v;
    const long *support_z;
    const double *reaction_q, *reaction_qdd, *reaction_load;
    double *q, *qd, *qdd, *f, *f_prev, *clock; /* clock: time, last dt, at rest */
    double *w_mid, *v_mid, *a_mid, *w_mid_static, *Rz;
    /* the loads now and a step ago: buffers (2, 4, cap) of rows x, y, Fz, Fy, and
     * index = (which buffer is now, loads in buffer 0, loads in buffer 1) */
    double *loads;
    long *index;
    long cap;
    /* scratch of cap entries: located loads now (a) and a step ago (b); work 4 n_modes */
    long *elem_a, *elem_b;
    double *bv_a, *bl_a, *bv_b, *bl_b, *work;
    double *field; /* 2 n_free_v + n_free_l: static fields of the loads now and before */
} bridge_t;

typedef struct {
    long e;
    int on;
    double w[6], dwdx[6], v[4]; /* shape-function weights on the element's DOFs */
} point_t;

/* The element under x (as numpy's searchsorted(node_x, x, "right") - 1, clipped) and the FE
 * shape functions there; points off the deck get zero weights (model.py: point_operator). */
static void locate(const bridge_t *b, double x, double y, point_t *p)
{
    const double *nx = b->node_x;
    long lo = 0, hi = b->n_nodes; /* first node > x lies in [lo, hi] */
    while (lo < hi) {
        long mid = (lo + hi) / 2;
        if (nx[mid] <= x) lo = mid + 1; else hi = mid;
    }
    long e = lo - 1;
    if (e < 0) e = 0;
    if (e > b->n_nodes - 2) e = b->n_nodes - 2;
    p->e = e;
    p->on = (x >= nx[0]) && (x <= nx[b->n_nodes - 1]);
    if (!p->on) {
        memset(p->w, 0, sizeof p->w);
        memset(p->dwdx, 0, sizeof p->dwdx);
        memset(p->v, 0, sizeof p->v);
        return;
    }
    double l = nx[e + 1] - nx[e], s = (x - nx[e]) / l, s2 = s * s, s3 = s2 * s;
    p->v[0] = p->w[0] = 1 - 3 * s2 + 2 * s3;
    p->v[1] = l * (s - 2 * s2 + s3);
    p->v[2] = p->w[3] = 3 * s2 - 2 * s3;
    p->v[3] = l * (s3 - s2);
    p->w[1] = -p->v[1]; /* vertical-plane slopes are -theta_y */
    p->w[4] = -p->v[3];
    p->w[2] = y * (1 - s);
    p->w[5] = y * s;
    p->dwdx[0] = (6 * s2 - 6 * s) / l;
    p->dwdx[1] = -(1 - 4 * s + 3 * s2);
    p->dwdx[2] = -y / l;
    p->dwdx[3] = -p->dwdx[0];
    p->dwdx[4] = -(3 * s2 - 2 * s);
    p->dwdx[5] = y / l;
}

/* Located loads: element and consistent nodal loads bv = -Fz w, bl = Fy v; returns how many
 * lie on the deck. */
static int locate_loads(const bridge_t *b, long n, const double *loads, long cap, long *elem,
                        double *bv, double *bl)
{
    int on = 0;
    point_t p;
    for (long j = 0; j < n; j++) {
        locate(b, loads[j], loads[cap + j], &p);
        double fz = loads[2 * cap + j], fy = loads[3 * cap + j];
        elem[j] = p.e;
        for (int a = 0; a < 6; a++) bv[6 * j + a] = -fz * p.w[a];
        for (int a = 0; a < 4; a++) bl[4 * j + a] = fy * p.v[a];
        on += p.on;
    }
    return on;
}

/* sum_j row[per * e_j + a] * b_j[a]: a DOF-group row (influence line) read at the loads */
static double row_at_loads(const double *row, int per, int n, const long *elem,
                           const double *bj)
{
    double sum = 0.0;
    int m = 2 * per;
    for (int j = 0; j < n; j++) {
        const double *r = row + per * elem[j];
        for (int a = 0; a < m; a++) sum += r[a] * bj[m * j + a];
    }
    return sum;
}

/* Advance by dt to the n <= cap loads given as rows x, y, Fz, Fy of ``in`` (row length ld),
 * which become the loads now (the others those a step ago); 1 if an input is not finite
 * (nothing changed then), else 0. BridgeModel.advance_loads. */
int bridge_advance(const bridge_t *b, int n, const double *in, int ld, double dt)
{
    double check = 0.0;
    for (int r = 0; r < 4; r++)
        for (int j = 0; j < n; j++) check += in[r * ld + j];
    if (!isfinite(check)) return 1;
    long now = 1 - b->index[0], cap = b->cap;
    double *loads = b->loads + now * 4 * cap;
    for (int r = 0; r < 4; r++) memcpy(loads + r * cap, in + r * ld, n * sizeof(double));
    b->index[0] = now;
    b->index[1 + now] = n;
    int nm = b->n_modes;
    long *elem = b->elem_a;
    double *bv = b->bv_a, *bl = b->bl_a;
    int on = locate_loads(b, n, loads, cap, elem, bv, bl);
    double *clock = b->clock;
    clock[1] = dt;
    if (clock[2] != 0.0 && on == 0) { /* a deck at rest with no load: only the clock moves */
        clock[0] += dt;
        return 0;
    }
    clock[2] = 0.0;
    double *f = b->work; /* the loads' modal force */
    for (int m = 0; m < nm; m++) f[m] = 0.0;
    for (int j = 0; j < n; j++) {
        const double *pv = b->phi_v + 6 * nm * elem[j], *pl = b->phi_l + 4 * nm * elem[j];
        for (int a = 0; a < 6; a++) {
            double bja = bv[6 * j + a];
            if (bja != 0.0)
                for (int m = 0; m < nm; m++) f[m] += bja * pv[a * nm + m];
        }
        for (int a = 0; a < 4; a++) {
            double bja = bl[4 * j + a];
            if (bja != 0.0)
                for (int m = 0; m < nm; m++) f[m] += bja * pl[a * nm + m];
        }
    }
    /* Newmark, beta = 1/4, gamma = 1/2, unit modal masses (model.py: _coefficients) */
    double a0 = 4 / (dt * dt), a1 = 2 / dt, a2 = 4 / dt;
    double c_static = b->correction ? 1.0 : 0.0;
    double *q_eff = b->work + nm;
    for (int m = 0; m < nm; m++) {
        double c = b->damping[m], q0 = b->q[m], qd0 = b->qd[m], qdd0 = b->qdd[m];
        double k_eff = b->omega2[m] + a0 + a1 * c;
        double rhs = f[m] + a0 * q0 + a2 * qd0 + qdd0 + c * (a1 * q0 + qd0);
        double q = rhs / k_eff;
        double qdd = a0 * (q - q0) - a2 * qd0 - qdd0;
        b->qd[m] = qd0 + 0.5 * dt * (qdd0 + qdd);
        b->q[m] = q;
        b->qdd[m] = qdd;
        b->f_prev[m] = b->f[m];
        b->f[m] = f[m];
        q_eff[m] = q - c_static * f[m] / b->omega2[m];
    }
    clock[0] += dt;
    /* span mid-points (model.py: _write_spans, _span_static) */
    for (int k = 0; k < b->n_spans; k++) {
        const double *pw = b->mid_phi_w + k * nm, *pv = b->mid_phi_v + k * nm;
        double w = 0.0, v = 0.0, a = 0.0, ws = 0.0, vs = 0.0;
        for (int m = 0; m < nm; m++) {
            w += pw[m] * q_eff[m];
            v += pv[m] * q_eff[m];
            a += pw[m] * b->qdd[m];
        }
        if (b->has_flex) {
            ws = row_at_loads(b->mid_static_w + 3 * b->n_nodes * k, 3, n, elem, bv);
            vs = row_at_loads(b->mid_static_v + 2 * b->n_nodes * k, 2, n, elem, bl);
        } else {
            for (int m = 0; m < nm; m++) {
                ws += pw[m] * f[m] / b->omega2[m];
                vs += pv[m] * f[m] / b->omega2[m];
            }
        }
        b->w_mid[k] = w + c_static * ws;
        b->v_mid[k] = v + c_static * vs;
        b->a_mid[k] = a;
        b->w_mid_static[k] = ws;
    }
    /* vertical reactions: K_z Phi q_eff + M_z Phi qdd + (c K_z K^-1 - E_z) F */
    if (b->reaction_q != NULL) {
        for (int i = 0; i < b->n_z; i++) {
            const double *rq = b->reaction_q + i * nm, *rqdd = b->reaction_qdd + i * nm;
            double r = row_at_loads(b->reaction_load + 3 * b->n_nodes * i, 3, n, elem, bv);
            for (int m = 0; m < nm; m++) r += rq[m] * q_eff[m] + rqdd[m] * b->qdd[m];
            b->Rz[b->support_z[i]] = r;
        }
    }
    return 0;
}

/* x = K^-1 b for the banded upper Cholesky factor U (K = U^T U) in LAPACK storage
 * band[(kd + i - j) * n + j] = U[i][j]: forward U^T y = b, then back U x = y, in place. */
static void banded_solve(const double *band, int kd, int n, double *x)
{
    for (int j = 0; j < n; j++) {
        double s = x[j];
        int i0 = j - kd > 0 ? j - kd : 0;
        for (int i = i0; i < j; i++) s -= band[(kd + i - j) * n + j] * x[i];
        x[j] = s / band[kd * n + j];
    }
    for (int i = n - 1; i >= 0; i--) {
        double s = x[i];
        int j1 = i + kd < n - 1 ? i + kd : n - 1;
        for (int j = i + 1; j <= j1; j++) s -= band[(kd + i - j) * n + j] * x[j];
        x[i] = s / band[kd * n + i];
    }
}

/* The static field of located loads on one DOF group's free DOFs, by one banded solve. */
static void static_field(const double *band, int kd, int n_free, const long *free, int per,
                         long n, const long *elem, const double *bj, double *x)
{
    int m = 2 * per;
    for (int i = 0; i < n_free; i++) x[i] = 0.0;
    for (long j = 0; j < n; j++)
        for (int a = 0; a < m; a++) {
            long r = free[per * elem[j] + a];
            if (r >= 0) x[r] += bj[m * j + a];
        }
    banded_solve(band, kd, n_free, x);
}

/* A field on p's element rows (group DOFs per e_p .. per e_p + 2 per - 1). */
static void field_rows(const double *x, const long *free, int per, long ep, double *g)
{
    for (int a = 0; a < 2 * per; a++) {
        long r = free[per * ep + a];
        g[a] = r >= 0 ? x[r] : 0.0;
    }
}

/* The static field K^-1 F of located loads at point p, contracted on p's element rows:
 * g[a] = sum_j flex[per e_p + a, per e_j + c] bj[c], a < 2 per. */
static void static_rows(const double *flex, int per, int dim, long ep, int n, const long *elem,
                        const double *bj, double *g)
{
    int m = 2 * per;
    for (int a = 0; a < m; a++) {
        const double *row = flex + (long)(per * ep + a) * dim;
        g[a] = row_at_loads(row, per, n, elem, bj);
    }
}

/* The deck now at points (x, y): w, dwdt, dwdx, v (BridgeModel.read). */
void bridge_read(const bridge_t *b, int n_points, const double *x, const double *y, double *w,
                 double *dwdt, double *dwdx, double *v)
{
    int nm = b->n_modes, correction = b->correction && b->has_flex;
    long now = b->index[0], cap = b->cap, n_now = b->index[1 + now];
    long n_before = b->index[2 - now];
    /* the modes' coordinates read below: q, qd, and the static parts f/w^2 now and before */
    double *qs = b->work, *qsb = b->work + nm;
    if (correction) {
        locate_loads(b, n_now, b->loads + now * 4 * cap, cap, b->elem_a, b->bv_a, b->bl_a);
        locate_loads(b, n_before, b->loads + (1 - now) * 4 * cap, cap, b->elem_b, b->bv_b,
                     b->bl_b);
        for (int m = 0; m < nm; m++) {
            qs[m] = b->f[m] / b->omega2[m];
            qsb[m] = b->f_prev[m] / b->omega2[m];
        }
    }
    /* the static field at the points: pairs of points and loads while they are few (no cost
     * grows with the mesh), one banded solve per field once a sweep is cheaper */
    double pairs = (double)n_points * (double)(2 * n_now + n_before) * 32.0;
    double sweeps = 3.0 * 2.0 * (b->n_free_v * (b->kd_v + 1.0) + b->n_free_l * (b->kd_l + 1.0));
    int banded = correction && pairs > sweeps;
    double *xv = b->field, *xvb = b->field + b->n_free_v, *xl = b->field + 2 * b->n_free_v;
    if (banded) {
        static_field(b->band_v, b->kd_v, b->n_free_v, b->free_v, 3, n_now, b->elem_a, b->bv_a, xv);
        static_field(b->band_v, b->kd_v, b->n_free_v, b->free_v, 3, n_before, b->elem_b,
                     b->bv_b, xvb);
        static_field(b->band_l, b->kd_l, b->n_free_l, b->free_l, 2, n_now, b->elem_a, b->bl_a, xl);
    }
    double *aw = b->work + 2 * nm, *ax = b->work + 3 * nm; /* shapes at the point */
    point_t p;
    for (int i = 0; i < n_points; i++) {
        locate(b, x[i], y[i], &p);
        if (!p.on) {
            w[i] = dwdt[i] = dwdx[i] = v[i] = 0.0;
            continue;
        }
        const double *pv = b->phi_v + 6 * nm * p.e, *pl = b->phi_l + 4 * nm * p.e;
        for (int m = 0; m < nm; m++) aw[m] = ax[m] = 0.0;
        for (int a = 0; a < 6; a++) {
            const double *row = pv + a * nm;
            double wa = p.w[a], xa = p.dwdx[a];
            for (int m = 0; m < nm; m++) {
                aw[m] += wa * row[m];
                ax[m] += xa * row[m];
            }
        }
        double sw = 0, st = 0, sx = 0, sv = 0;  /* modal parts */
        double rw = 0, rwb = 0, rx = 0, rv = 0; /* the modes' static parts */
        for (int m = 0; m < nm; m++) {
            sw += aw[m] * b->q[m];
            st += aw[m] * b->qd[m];
            sx += ax[m] * b->q[m];
        }
        for (int a = 0; a < 4; a++) {
            const double *row = pl + a * nm;
            double va = p.v[a], s = 0, r = 0;
            for (int m = 0; m < nm; m++) {
                s += row[m] * b->q[m];
                if (correction) r += row[m] * qs[m];
            }
            sv += va * s;
            rv += va * r;
        }
        if (correction) {
            for (int m = 0; m < nm; m++) {
                rw += aw[m] * qs[m];
                rwb += aw[m] * qsb[m];
                rx += ax[m] * qs[m];
            }
            double g[6], gb[6], gl[4];
            if (banded) {
                field_rows(xv, b->free_v, 3, p.e, g);
                field_rows(xvb, b->free_v, 3, p.e, gb);
                field_rows(xl, b->free_l, 2, p.e, gl);
            } else {
                static_rows(b->flex_v, 3, 3 * b->n_nodes, p.e, (int)n_now, b->elem_a, b->bv_a, g);
                static_rows(b->flex_v, 3, 3 * b->n_nodes, p.e, (int)n_before, b->elem_b,
                            b->bv_b, gb);
                static_rows(b->flex_l, 2, 2 * b->n_nodes, p.e, (int)n_now, b->elem_a, b->bl_a,
                            gl);
            }
            double ws = 0, wsb = 0, xs = 0, vs = 0;
            for (int a = 0; a < 6; a++) {
                ws += p.w[a] * g[a];
                wsb += p.w[a] * gb[a];
                xs += p.dwdx[a] * g[a];
            }
            for (int a = 0; a < 4; a++) vs += p.v[a] * gl[a];
            double res = ws - rw, res_before = wsb - rwb;
            sw += res;
            st += (res - res_before) / b->clock[1];
            sx += xs - rx;
            sv += vs - rv;
        }
        w[i] = sw;
        dwdt[i] = st;
        dwdx[i] = sx;
        v[i] = sv;
    }
}
