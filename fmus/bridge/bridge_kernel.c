/* The bridge step of fmus/bridge/model.py, compiled: the same arithmetic as
 * BridgeModel.advance and BridgeModel.read (their numpy code is the definition and the tests'
 * reference; tests/unit/test_bridge_kernel.py checks the two agree to round-off).
 *
 * Everything is owned by Python (numpy arrays of fmus/bridge/reduced.py, of the model's state
 * and of the kernel's scratch, fmus/bridge/kernel.py); bridge_t only points at them. Shapes,
 * row-major:
 *   phi_v (n_elem, 6, n_modes), phi_l (n_elem, 4, n_modes): modes on an element's vertical
 *     DOFs (w, theta_y, theta_x at both nodes) and lateral DOFs (v, theta_z);
 *   flex_v (3 n_nodes)^2, flex_l (2 n_nodes)^2: static flexibility of the two DOF groups;
 *   mid_* (n_spans, .), reaction_* (n_z, .): span mid-points and vertical supports;
 *   loads (2, 4, cap): the loads now and a step ago, rows x, y, Fz, Fy.
 * Units are SI throughout; signs as in model.py (Fz > 0 pushes the deck down).
 *
 * How the work is ordered (the numbers are model.py's, the order of the sums differs):
 * the located loads are gathered on the nodes they load (``nodal_t``: a node's three
 * vertical and two lateral consistent nodal loads, for the nodes touched only), so that the
 * modal force, the span and support outputs and the static field cost per loaded node; a read
 * works per node of the points' elements (the modes' values there once per node, however many
 * points share it). Nothing is per DOF of the mesh, except the banded sweep of the static
 * field, taken only where it is cheaper than pairs of nodes (bridge_read). The loads' nodal
 * gathers and static fields are kept between calls, each stamped with the content stamp of the
 * load buffer it was made from (``index[3 + buffer]``, which every write of a buffer bumps,
 * Python's too): the loads of a step ago are this step's loads a step later.
 */
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC optimize("O3") /* vectorise the loops over modes (no fast-math: sums stay IEEE) */
#endif
#include <math.h>
#include <string.h>

/* the located loads of one load buffer gathered on the nodes they load */
typedef struct {
    long stamp;      /* content stamp of the buffer it was built from; -1: none */
    long count;      /* nodes loaded */
    long *nodes;     /* (n_nodes,) the nodes loaded, count of them */
    long *slot;      /* (n_nodes,) position of a node in ``nodes``, -1 if not loaded */
    double *fv;      /* (count, 3) nodal loads on the vertical DOFs (w, theta_y, theta_x) */
    double *fl;      /* (count, 2) nodal loads on the lateral DOFs (v, theta_z) */
    long *elem;      /* (cap,) each load's element (a hint for the next location) */
    long on;         /* loads on the deck */
    /* the exact static field K^-1 F of these loads, by banded sweeps (model.py _static_at),
     * on each group's free DOFs; stamps as above, -1: not computed */
    long field_stamp_v, field_stamp_l;
    double *field_v, *field_l; /* (n_free_v,), (n_free_l,) */
} nodal_t;

typedef struct {
    int n_nodes, n_modes, n_spans, n_z;
    int correction;       /* add the mode-acceleration static correction */
    int has_flex;         /* FE model: exact statics from flex_*, else the modal sum */
    const double *node_x, *omega2, *damping;
    const double *phi_v, *phi_l, *flex_v, *flex_l;
    /* the same flexibilities as the upper Cholesky factors U (K = U^T U) of each group's
     * free-DOF stiffness, half-bandwidth kd, twice: by rows (n_free, kd + 1), row j
     * U[j][j .. j + kd], and by columns (n_free, kd + 1), column j U[j - kd .. j][j], each
     * with 1 / U[j][j] in place of U[j][j]; free_*: row of a group DOF there, -1 if
     * restrained */
    int kd_v, kd_l, n_free_v, n_free_l;
    const double *band_rows_v, *band_cols_v, *band_rows_l, *band_cols_l;
    const long *free_v, *free_l;
    const double *mid_phi_w, *mid_phi_v, *mid_static_w, *mid_static_v;
    const long *support_z;
    const double *reaction_q, *reaction_qdd, *reaction_load;
    /* the exact modal step of length *step_dt under loads linear over it (modal_step.py):
     * (n_modes, 8) per mode q <- P0 q + P1 q' + P4 f0 + P5 f1, q' <- P2 q + P3 q' + P6 f0
     * + P7 f1; Python fills it for a new dt (the step returns 2 until it has) */
    const double *propagator, *step_dt;
    double *q, *qd, *qdd, *f, *f_prev, *clock; /* clock: time, last dt, at rest */
    double *w_mid, *v_mid, *a_mid, *w_mid_static, *Rz;
    /* the loads now and a step ago: buffers (2, 4, cap) of rows x, y, Fz, Fy, and index =
     * (which buffer is now, loads in buffer 0, in buffer 1, content stamps of buffers 0, 1) */
    double *loads;
    long *index;
    long cap;
    nodal_t *nodal;       /* [2]: the gathers of load buffers 0 and 1 */
    double *work;         /* 4 n_modes */
    /* per node of a read: the read it was last computed for, and its 16 values (modal
     * w, theta_y, theta_x of q_e and of qd_e, modal v, theta_z of q_e; static vertical now,
     * before, static lateral now) */
    long *node_read;      /* (n_nodes,) */
    double *node_values;  /* (n_nodes, 16) */
    long *reads;          /* [1]: reads so far */
} bridge_t;

typedef struct {
    long e;
    int on;
    double w[6], dwdx[6], v[4]; /* shape-function weights on the element's DOFs */
} point_t;

/* The element under x (as numpy's searchsorted(node_x, x, "right") - 1, clipped), tried
 * first at ``hint`` (the element of the same load a step ago), and the FE shape functions
 * there; points off the deck get zero weights (model.py: point_operator). */
static void locate(const bridge_t *b, double x, double y, long hint, point_t *p)
{
    const double *nx = b->node_x;
    long last = b->n_nodes - 2, e;
    if (hint >= 0 && hint <= last && nx[hint] <= x && (hint == last || x < nx[hint + 1])) {
        e = hint;
    } else {
        long lo = 0, hi = b->n_nodes; /* first node > x lies in [lo, hi] */
        while (lo < hi) {
            long mid = (lo + hi) / 2;
            if (nx[mid] <= x) lo = mid + 1; else hi = mid;
        }
        e = lo - 1;
        if (e < 0) e = 0;
        if (e > last) e = last;
    }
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

/* The modes on node i's vertical DOFs (3 rows of n_modes) and lateral DOFs (2 rows): rows of
 * the element table, of element i (its first node) or, for the last node, of the last one. */
static const double *node_phi_v(const bridge_t *b, long i)
{
    long n_elem = b->n_nodes - 1, nm = b->n_modes;
    return i < n_elem ? b->phi_v + 6 * nm * i : b->phi_v + 6 * nm * (n_elem - 1) + 3 * nm;
}

static const double *node_phi_l(const bridge_t *b, long i)
{
    long n_elem = b->n_nodes - 1, nm = b->n_modes;
    return i < n_elem ? b->phi_l + 4 * nm * i : b->phi_l + 4 * nm * (n_elem - 1) + 2 * nm;
}

/* Gather load buffer ``which`` (n loads) on its nodes: the consistent nodal loads of each
 * load on the deck, -Fz w on the vertical and Fy v on the lateral DOFs of its element's two
 * nodes (model.py: Loads.at). */
static void gather(const bridge_t *b, int which)
{
    nodal_t *g = &b->nodal[which];
    long cap = b->cap, n = b->index[1 + which];
    const double *loads = b->loads + which * 4 * cap;
    for (long k = 0; k < g->count; k++) g->slot[g->nodes[k]] = -1;
    g->count = 0;
    g->on = 0;
    point_t p;
    for (long j = 0; j < n; j++) {
        locate(b, loads[j], loads[cap + j], g->elem[j], &p);
        g->elem[j] = p.e;
        if (!p.on) continue;
        g->on++;
        double fz = loads[2 * cap + j], fy = loads[3 * cap + j];
        for (int side = 0; side < 2; side++) {
            long node = p.e + side, k = g->slot[node];
            if (k < 0) {
                k = g->slot[node] = g->count++;
                g->nodes[k] = node;
                memset(g->fv + 3 * k, 0, 3 * sizeof(double));
                memset(g->fl + 2 * k, 0, 2 * sizeof(double));
            }
            for (int d = 0; d < 3; d++) g->fv[3 * k + d] += -fz * p.w[3 * side + d];
            for (int d = 0; d < 2; d++) g->fl[2 * k + d] += fy * p.v[2 * side + d];
        }
    }
    g->stamp = b->index[3 + which];
}

/* The gather of load buffer ``which``, rebuilt if the buffer changed since. */
static const nodal_t *gathered(const bridge_t *b, int which)
{
    if (b->nodal[which].stamp != b->index[3 + which]) gather(b, which);
    return &b->nodal[which];
}

/* sum over the loaded nodes of row . F for a row over a DOF group (per DOFs per node): an
 * influence line read at the gathered loads */
static double row_at_nodes(const double *row, int per, const nodal_t *g)
{
    const double *fj = per == 3 ? g->fv : g->fl;
    double sum = 0.0;
    for (long k = 0; k < g->count; k++) {
        const double *r = row + per * g->nodes[k];
        for (int d = 0; d < per; d++) sum += r[d] * fj[per * k + d];
    }
    return sum;
}

/* Advance by dt to the n <= cap loads given as rows x, y, Fz, Fy of ``in`` (row length ld),
 * which become the loads now (the others those a step ago); 1 if an input is not finite, 2 if
 * the propagator is not that of dt (nothing changed then), else 0. BridgeModel.advance_loads. */
int bridge_advance(const bridge_t *b, int n, const double *in, int ld, double dt)
{
    if (dt != *b->step_dt) return 2;
    double check = 0.0;
    for (int r = 0; r < 4; r++)
        for (int j = 0; j < n; j++) check += in[r * ld + j];
    if (!isfinite(check)) return 1;
    int now = 1 - (int)b->index[0];
    long cap = b->cap;
    double *loads = b->loads + now * 4 * cap;
    for (int r = 0; r < 4; r++) memcpy(loads + r * cap, in + r * ld, n * sizeof(double));
    b->index[0] = now;
    b->index[1 + now] = n;
    b->index[3 + now]++; /* a new content: the gather below, and no static field yet */
    /* the hint of each load's element: where it was a step ago */
    const nodal_t *before = &b->nodal[1 - now];
    if (before->stamp == b->index[4 - now])
        memcpy(b->nodal[now].elem, before->elem, n * sizeof(long));
    gather(b, now);
    const nodal_t *g = &b->nodal[now];
    int nm = b->n_modes;
    double *clock = b->clock;
    clock[1] = dt;
    if (clock[2] != 0.0 && g->on == 0) { /* a deck at rest with no load: only the clock moves */
        clock[0] += dt;
        return 0;
    }
    clock[2] = 0.0;
    double *f = b->work; /* the loads' modal force Phi^T F */
    for (int m = 0; m < nm; m++) f[m] = 0.0;
    for (long k = 0; k < g->count; k++) {
        const double *pv = node_phi_v(b, g->nodes[k]), *pl = node_phi_l(b, g->nodes[k]);
        const double *fv = g->fv + 3 * k, *fl = g->fl + 2 * k;
        for (int m = 0; m < nm; m++)
            f[m] += fv[0] * pv[m] + fv[1] * pv[nm + m] + fv[2] * pv[2 * nm + m]
                    + fl[0] * pl[m] + fl[1] * pl[nm + m];
    }
    /* the exact step under the modal force linear from f(t) to f(t + dt) (modal_step.py) */
    double c_static = b->correction ? 1.0 : 0.0;
    double *q_eff = b->work + nm;
    for (int m = 0; m < nm; m++) {
        const double *p = b->propagator + 8 * m;
        double q0 = b->q[m], qd0 = b->qd[m], f0 = b->f[m], f1 = f[m];
        double q = p[0] * q0 + p[1] * qd0 + p[4] * f0 + p[5] * f1;
        double qd = p[2] * q0 + p[3] * qd0 + p[6] * f0 + p[7] * f1;
        b->qdd[m] = f1 - b->damping[m] * qd - b->omega2[m] * q;
        b->q[m] = q;
        b->qd[m] = qd;
        b->f_prev[m] = f0;
        b->f[m] = f1;
        q_eff[m] = q - c_static * f1 / b->omega2[m];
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
            ws = row_at_nodes(b->mid_static_w + 3 * b->n_nodes * k, 3, g);
            vs = row_at_nodes(b->mid_static_v + 2 * b->n_nodes * k, 2, g);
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
            double r = row_at_nodes(b->reaction_load + 3 * b->n_nodes * i, 3, g);
            for (int m = 0; m < nm; m++) r += rq[m] * q_eff[m] + rqdd[m] * b->qdd[m];
            b->Rz[b->support_z[i]] = r;
        }
    }
    return 0;
}

/* One system K x = b of a banded solve: the factor U by rows and by columns (bridge_t), and x
 * (b on entry, x on return). */
typedef struct {
    const double *rows, *cols;
    int kd, n;
    double *x;
} banded_t;

/* row j of the forward sweep U^T y = b: x[j] has had the terms of every row above taken off
 * (in increasing row order, as a sum along the row would take them), so it is y[j] once
 * scaled by 1 / U[j][j]; its own terms then go to the kd rows below. The chain from row to
 * row is two products and a difference, not the kd products of a sum along the row and a
 * division. */
static inline void forward_row(const banded_t *s, int j)
{
    int kd = s->kd, last = j + kd < s->n - 1 ? j + kd : s->n - 1;
    const double *u = s->rows + (long)j * (kd + 1); /* U[j][j + k] at k > 0, 1/U[j][j] at 0 */
    double *x = s->x, xj = x[j] * u[0];
    x[j] = xj;
    for (int i = j + 1; i <= last; i++) x[i] -= u[i - j] * xj;
}

/* row i of the back sweep U x = y, from the last row up: likewise, its terms go to the kd rows
 * above (each row's terms are taken off from the farthest column in) */
static inline void back_row(const banded_t *s, int i)
{
    int kd = s->kd, first = i - kd > 0 ? i - kd : 0;
    const double *u = s->cols + (long)i * (kd + 1); /* U[i - k][i] at kd - k, 1/U[i][i] at kd */
    double *x = s->x, xi = x[i] * u[kd];
    x[i] = xi;
    for (int r = first; r < i; r++) x[r] -= u[kd - (i - r)] * xi;
}

/* The ``count`` systems solved side by side, row by row: each row of a sweep waits on the
 * row before, so independent systems interleaved keep several rows in flight (the arithmetic
 * of each is that of its own solve, in the same order). */
static void banded_solve(const banded_t *systems, int count)
{
    int rows = 0;
    for (int k = 0; k < count; k++) rows = systems[k].n > rows ? systems[k].n : rows;
    for (int j = 0; j < rows; j++)
        for (int k = 0; k < count; k++)
            if (j < systems[k].n) forward_row(&systems[k], j);
    for (int r = 0; r < rows; r++)
        for (int k = 0; k < count; k++)
            if (r < systems[k].n) back_row(&systems[k], systems[k].n - 1 - r);
}

/* The right-hand side of the static field of gathered loads on one DOF group's free DOFs
 * into x, as a system to solve. */
static banded_t static_load(const double *rows, const double *cols, int kd, int n_free,
                            const long *free, int per, const double *fj, const nodal_t *g,
                            double *x)
{
    for (int i = 0; i < n_free; i++) x[i] = 0.0;
    for (long k = 0; k < g->count; k++)
        for (int d = 0; d < per; d++) {
            long r = free[per * g->nodes[k] + d];
            if (r >= 0) x[r] += fj[per * k + d];
        }
    banded_t system = {rows, cols, kd, n_free, x};
    return system;
}

/* The static field of gathered loads at node i's ``per`` DOFs of one group: from the banded
 * field, or summed over the loaded nodes from the flexibility (pairs of nodes). */
static void field_at(const double *field, const double *flex, const long *free, int per,
                     int dim, long i, const double *fj, const nodal_t *g, double *out)
{
    if (field != NULL) {
        for (int d = 0; d < per; d++) {
            long r = free[per * i + d];
            out[d] = r >= 0 ? field[r] : 0.0;
        }
        return;
    }
    for (int d = 0; d < per; d++) out[d] = 0.0;
    for (long k = 0; k < g->count; k++) {
        const double *f = fj + per * k;
        long col = per * g->nodes[k];
        for (int d = 0; d < per; d++) {
            const double *row = flex + (long)(per * i + d) * dim + col;
            for (int c = 0; c < per; c++) out[d] += row[c] * f[c];
        }
    }
}

/* The deck now at points (x, y): w, dwdt, dwdx, v (BridgeModel.read).
 *
 * With the correction, in model.py's terms, w = Phi(p) q + (G F)(p) - Phi(p) q_s and
 * dwdt = Phi(p) qd + the rate of the static residual over the last step, with q_s = f/w^2:
 * here Phi(p) (q - q_s) + (G F)(p) and Phi(p) (qd - (q_s - q_s,before)/dt) + the rate of
 * (G F)(p), the modes' parts taken once per node of the points' elements. */
void bridge_read(const bridge_t *b, int n_points, const double *x, const double *y, double *w,
                 double *dwdt, double *dwdx, double *v)
{
    int nm = b->n_modes, correction = b->correction && b->has_flex;
    int now = (int)b->index[0];
    double dt = b->clock[1];
    double *qe = b->work, *qde = b->work + nm; /* the coordinates the points read */
    const nodal_t *gn = NULL, *gb = NULL;
    const double *field_v = NULL, *field_vb = NULL, *field_l = NULL;
    if (correction) {
        gn = gathered(b, now);
        gb = gathered(b, 1 - now);
        for (int m = 0; m < nm; m++) {
            double qs = b->f[m] / b->omega2[m], qsb = b->f_prev[m] / b->omega2[m];
            qe[m] = b->q[m] - qs;
            qde[m] = b->qd[m] - (qs - qsb) / dt;
        }
        /* the static fields at the points' nodes: pairs of nodes with the loaded nodes, or
         * one banded sweep per field (a field of the loads a step ago is kept from then) */
        nodal_t *mn = &b->nodal[now], *mb = &b->nodal[1 - now];
        int have_v = mn->field_stamp_v == mn->stamp, have_l = mn->field_stamp_l == mn->stamp;
        int have_vb = mb->field_stamp_v == mb->stamp;
        double nodes = 2.0 * n_points;
        double pairs = nodes * (9.0 * (gn->count + gb->count) + 4.0 * gn->count);
        double sweep_v = 2.0 * b->n_free_v * (b->kd_v + 1.0);
        double sweep_l = 2.0 * b->n_free_l * (b->kd_l + 1.0);
        double sweeps = (have_v ? 0 : sweep_v) + (have_vb ? 0 : sweep_v) + (have_l ? 0 : sweep_l);
        if (pairs > sweeps) {
            banded_t systems[3];
            int count = 0;
            if (!have_v) {
                systems[count++] = static_load(b->band_rows_v, b->band_cols_v, b->kd_v,
                                               b->n_free_v, b->free_v, 3, gn->fv, gn, mn->field_v);
                mn->field_stamp_v = mn->stamp;
            }
            if (!have_vb) {
                systems[count++] = static_load(b->band_rows_v, b->band_cols_v, b->kd_v,
                                               b->n_free_v, b->free_v, 3, gb->fv, gb, mb->field_v);
                mb->field_stamp_v = mb->stamp;
            }
            if (!have_l) {
                systems[count++] = static_load(b->band_rows_l, b->band_cols_l, b->kd_l,
                                               b->n_free_l, b->free_l, 2, gn->fl, gn, mn->field_l);
                mn->field_stamp_l = mn->stamp;
            }
            banded_solve(systems, count);
            field_v = mn->field_v;
            field_vb = mb->field_v;
            field_l = mn->field_l;
        }
    } else {
        memcpy(qe, b->q, nm * sizeof(double));
        memcpy(qde, b->qd, nm * sizeof(double));
    }
    long read = ++b->reads[0];
    const long *hints = b->nodal[now].elem;
    long n_hints = b->index[1 + now];
    point_t p;
    for (int i = 0; i < n_points; i++) {
        locate(b, x[i], y[i], i < n_hints ? hints[i] : -1, &p);
        if (!p.on) {
            w[i] = dwdt[i] = dwdx[i] = v[i] = 0.0;
            continue;
        }
        const double *u[2];
        for (int side = 0; side < 2; side++) {
            long node = p.e + side;
            double *val = b->node_values + 16 * node;
            u[side] = val;
            if (b->node_read[node] == read) continue;
            b->node_read[node] = read;
            /* the modes at the node: 6 sums over the modes, side by side */
            const double *pv = node_phi_v(b, node), *pl = node_phi_l(b, node);
            double s0 = 0, s1 = 0, s2 = 0, t0 = 0, t1 = 0, t2 = 0, l0 = 0, l1 = 0;
            for (int m = 0; m < nm; m++) {
                double r0 = pv[m], r1 = pv[nm + m], r2 = pv[2 * nm + m];
                s0 += r0 * qe[m];
                s1 += r1 * qe[m];
                s2 += r2 * qe[m];
                t0 += r0 * qde[m];
                t1 += r1 * qde[m];
                t2 += r2 * qde[m];
                l0 += pl[m] * qe[m];
                l1 += pl[nm + m] * qe[m];
            }
            val[0] = s0, val[1] = s1, val[2] = s2, val[3] = t0, val[4] = t1, val[5] = t2;
            val[6] = l0, val[7] = l1;
            if (correction) {
                field_at(field_v, b->flex_v, b->free_v, 3, 3 * b->n_nodes, node, gn->fv, gn,
                         val + 8);
                field_at(field_vb, b->flex_v, b->free_v, 3, 3 * b->n_nodes, node, gb->fv, gb,
                         val + 11);
                field_at(field_l, b->flex_l, b->free_l, 2, 2 * b->n_nodes, node, gn->fl, gn,
                         val + 14);
            } else {
                memset(val + 8, 0, 8 * sizeof(double));
            }
        }
        double sw = 0, st = 0, sx = 0, sv = 0, ws = 0, wsb = 0, xs = 0, vs = 0;
        for (int side = 0; side < 2; side++) {
            const double *val = u[side], *pw = p.w + 3 * side, *px = p.dwdx + 3 * side;
            const double *pv = p.v + 2 * side;
            for (int d = 0; d < 3; d++) {
                sw += pw[d] * val[d];
                st += pw[d] * val[3 + d];
                sx += px[d] * val[d];
                ws += pw[d] * val[8 + d];
                wsb += pw[d] * val[11 + d];
                xs += px[d] * val[8 + d];
            }
            for (int d = 0; d < 2; d++) {
                sv += pv[d] * val[6 + d];
                vs += pv[d] * val[14 + d];
            }
        }
        w[i] = sw + ws;
        dwdt[i] = correction ? st + (ws - wsb) / dt : st;
        dwdx[i] = sx + xs;
        v[i] = sv + vs;
    }
}

/* One step's calls on fixed arrays, each with one argument (an FMU's; kernel.py: bind). */
typedef struct {
    const bridge_t *bridge;
    int n, ld;            /* loads in ``loads`` (rows x, y, Fz, Fy of length ld) */
    const double *loads;
    double dt;
    int n_points;         /* points read at x, y into w, dwdt, dwdx, v */
    const double *x, *y;
    double *w, *dwdt, *dwdx, *v;
} bridge_call_t;

int bridge_call_advance(const bridge_call_t *c)
{
    return bridge_advance(c->bridge, c->n, c->loads, c->ld, c->dt);
}

void bridge_call_read(const bridge_call_t *c)
{
    bridge_read(c->bridge, c->n_points, c->x, c->y, c->w, c->dwdt, c->dwdx, c->v);
}
