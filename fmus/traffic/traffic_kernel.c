/* The per-step path of fmus/traffic/model.py, compiled: TrafficModel.advance between two CA
 * nodes, i.e. kinematics.evaluate and eval_quintic at time t for the vehicles of the current
 * interval, global_x, the zone, SlotTable.update and the slot outputs, in one call. Their numpy
 * code is the definition and the tests' reference (tests/unit/test_traffic_kernel.py checks
 * that the two agree); this file repeats its arithmetic operation for operation, so that the
 * positions, and with them every zone and slot decision, are the same numbers.
 *
 * The automaton, the node update and the statistics stay in Python: once per CA step
 * (TrafficModel._build_interval) the model points traffic_t at the new interval's arrays.
 * Everything is owned by Python (numpy arrays); traffic_t only points at it. Shapes:
 *   vid, lane, vtype, p, lat_t0: (n,); V: (n, 3) = V_k-1, V_k, V_k+1; lat_coef: (n, 6);
 *   scratch x, lap, in_zone, has_slot: (>= n,); slot arrays and outputs: (n_slots,).
 * Units SI: m, s, m/s; lanes 0-based inside, 1-based in the outputs.
 */
#include <math.h>
#include <stdint.h>

typedef struct {
    /* the interval [t_K, t_K+1] and its vehicles, ascending vid */
    int64_t n, K;
    const int64_t *vid, *lane, *vtype;
    const double *p, *V, *lat_coef, *lat_t0;
    /* per-vehicle scratch */
    double *x;
    int64_t *lap;
    uint8_t *in_zone, *has_slot;
    /* the road and the zone */
    double dt, wrap, x_offset, zone_start, zone_end, lane_change_duration, parked_y;
    int64_t ring; /* 1: x wraps at wrap (laps counted), 0: open road */
    /* the slot table (SlotTable: holder vid or -1, its lap, let go in the last update) */
    int64_t n_slots;
    const int64_t *slot_type;
    int64_t *holder, *slot_lap, *index;
    uint8_t *cooling;
    /* outputs per slot */
    uint8_t *active;
    int64_t *out_lane;
    double *out_y, *out_x, *out_v;
    /* after a call: vehicles in the zone; when a type ran out of slots, which and counts */
    int64_t n_in_zone, need_type, need_in_zone, need_cooling;
} traffic_t;

static double clip(double v, double lo, double hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

/* numpy's float remainder (npy_divmod): the sign of the divisor */
static double np_mod(double a, double b)
{
    double mod = fmod(a, b);
    if (mod != 0.0) {
        if ((b < 0) != (mod < 0)) mod += b;
    } else {
        mod = copysign(0.0, b);
    }
    return mod;
}

/* first index with vid[j] >= key (numpy searchsorted "left") */
static int64_t lower_bound(const int64_t *a, int64_t n, int64_t key)
{
    int64_t lo = 0, hi = n;
    while (lo < hi) {
        int64_t mid = lo + (hi - lo) / 2;
        if (a[mid] < key) lo = mid + 1; else hi = mid;
    }
    return lo;
}

/* Advance the outputs to time t in the current interval; returns the vehicles in the zone,
 * or -1 if a type has no free slot for a vehicle entering the zone (need_* say which and how
 * many; the slot table is then left as SlotTable.update leaves it when it raises). */
int64_t traffic_step(traffic_t *s, double t)
{
    const int64_t n = s->n;
    const double dt = s->dt;
    /* kinematics.evaluate: tau clipped, basis integrals (same operation order as numpy) */
    double tau = clip((t - (double)s->K * dt) / dt, 0.0, 1.0);
    double sm = 1.0 - tau;
    double wv0 = 1.0 + 2.0 * tau - 2.0 * tau * tau;
    double i_p = pow(tau, 3.0) / 6.0;
    double i_m = (1.0 - pow(sm, 3.0)) / 6.0;
    double i_0 = tau - i_p - i_m;
    int64_t n_in = 0;
    for (int64_t i = 0; i < n; i++) {
        const double *V = s->V + 3 * i;
        double X = s->p[i] + dt * ((V[1] - V[0]) / 6.0 + V[0] * i_m + V[1] * i_0 + V[2] * i_p);
        double xg;
        if (s->ring) {
            s->lap[i] = (int64_t)floor(X / s->wrap);
            xg = s->x_offset + np_mod(X, s->wrap);
        } else {
            s->lap[i] = 0;
            xg = s->x_offset + X;
        }
        s->x[i] = xg;
        s->in_zone[i] = (xg >= s->zone_start) & (xg <= s->zone_end);
        n_in += s->in_zone[i];
        s->has_slot[i] = 0;
    }
    s->n_in_zone = n_in;

    /* SlotTable.update: keep the holders still in the zone on the same lap, let go the rest */
    const int64_t ns = s->n_slots;
    for (int64_t k = 0; k < ns; k++) {
        s->cooling[k] = 0;
        s->index[k] = -1;
        int64_t h = s->holder[k];
        if (h < 0) continue;
        int64_t j = lower_bound(s->vid, n, h);
        if (j < n && s->vid[j] == h && s->in_zone[j] && s->lap[j] == s->slot_lap[k]) {
            s->index[k] = j;
            s->has_slot[j] = 1;
        } else {
            s->holder[k] = -1;
            s->cooling[k] = 1;
        }
    }
    /* a vehicle in the zone without a slot takes the lowest free one of its type */
    for (int64_t i = 0; i < n; i++) {
        if (!s->in_zone[i] || s->has_slot[i]) continue;
        int64_t type = s->vtype[i], k = 0;
        while (k < ns && !(s->slot_type[k] == type && s->holder[k] < 0 && !s->cooling[k])) k++;
        if (k == ns) {
            int64_t in_zone = 0, cooling = 0;
            for (int64_t m = 0; m < n; m++) in_zone += s->in_zone[m] && s->vtype[m] == type;
            for (int64_t m = 0; m < ns; m++) cooling += s->cooling[m] && s->slot_type[m] == type;
            s->need_type = type;
            s->need_in_zone = in_zone;
            s->need_cooling = cooling;
            return -1;
        }
        s->holder[k] = s->vid[i];
        s->slot_lap[k] = s->lap[i];
        s->index[k] = i;
    }

    /* the outputs: a slot's vehicle, or parked at the zone start */
    const double T = s->lane_change_duration;
    for (int64_t k = 0; k < ns; k++) {
        int64_t i = s->index[k];
        if (i < 0) {
            s->active[k] = 0;
            s->out_x[k] = s->zone_start;
            s->out_v[k] = 0.0;
            s->out_lane[k] = 1;
            s->out_y[k] = s->parked_y;
            continue;
        }
        const double *V = s->V + 3 * i, *c = s->lat_coef + 6 * i;
        double v = 0.5 * (V[0] * sm * sm + V[1] * wv0 + V[2] * tau * tau);
        double u = clip(t - s->lat_t0[i], 0.0, T);
        s->active[k] = 1;
        s->out_x[k] = s->x[i];
        s->out_v[k] = v;
        s->out_lane[k] = s->lane[i] + 1;
        s->out_y[k] = c[0] + u * (c[1] + u * (c[2] + u * (c[3] + u * (c[4] + u * c[5]))));
    }
    return n_in;
}
