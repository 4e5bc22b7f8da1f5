/* The step of the traffic automaton (fmus/traffic/ca.py), compiled: lane changes (rule 0), the
 * speed rules 1-4, the move and, on an open road, the exits and arrivals, for one or many steps
 * in one call. ca.numpy_step is the definition and the tests' reference
 * (tests/unit/test_traffic_ca_kernel.py checks that both give the same states, bit for bit);
 * this file repeats its decisions with the same integer arithmetic and, for rule 3, the same
 * IEEE double operations in the same order.
 *
 * The random numbers are not drawn here: Python draws them from the numpy Generator in
 * ca.py's order and passes them in. Per step, with n the vehicles at the start of the step,
 * u holds, for the rules that draw (ca_t says which):
 *   n for lane changes | n for rule 3 | n for rule 4 | n_lanes for the arrivals (open road)
 * vehicle i taking element i of each part. The type of an arriving vehicle is drawn in Python
 * too (rng.choice, before the call) and waits in queue_type.
 *
 * Everything is owned by Python (numpy arrays); ca_t only points at it. The state arrays have
 * room for cap vehicles (an open road appends up to n_lanes per step); the scratch holds
 * CA_SCRATCH(cap, n_cells) int64. Units: cells and steps.
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>

/* ca.NO_LEADER_GAP: the gap where there is no vehicle ahead */
#define NO_LEADER_GAP ((int64_t)1 << 30)

typedef struct {
    /* CAParams */
    int64_t n_cells, n_lanes;
    int64_t ring;          /* 1: ring, 0: open road */
    int64_t lane_change;   /* 1: rule 0 runs (two lanes and lane_change) */
    int64_t safe_back_gap; /* CAParams.safe_back_gap, cells */
    int64_t lengths[3], vmaxes[3];
    double kappa, p_slow, p_change, arrival_prob;
    /* CAState: n vehicles, ascending vid, in arrays of room cap */
    int64_t n, cap;
    int64_t *pos, *vel, *lane, *vtype, *length, *vmax, *vid, *start, *odo;
    int64_t step, next_vid, n_lane_changes;
    int64_t queue[2], queue_type[2];
    /* scratch of CA_SCRATCH(cap, n_cells) int64 */
    int64_t *scratch;
} ca_t;

/* order, merge buffer, lane lists, leader, gap, work: cap each; the lane views' fronts and
 * lengths: 3 cap + 4 each (both lanes unrolled, with sentinels); the counting sort's counts:
 * n_cells + 1 */
#define CA_SCRATCH(cap, n_cells) (12 * (cap) + 8 + (n_cells) + 1)

/* error codes of ca_run */
#define CA_NO_ROOM (-1)   /* an open road's step needs n + n_lanes <= cap */
#define CA_BAD_LANE (-2)  /* a vehicle's lane is outside 0 .. n_lanes - 1 */
#define CA_NO_TYPE (-3)   /* a queue waits without the type of its next vehicle */
#define CA_BAD_POSITION (-4) /* off the road: ring front outside 0 .. n_cells - 1, open road
                              * vehicle not within 0 .. n_cells - 1 */

/* Python's (and numpy's) integer remainder: the sign of the divisor */
static int64_t floor_mod(int64_t a, int64_t b)
{
    int64_t r = a % b;
    return (r != 0 && ((r < 0) != (b < 0))) ? r + b : r;
}

/* floor_mod(a, b) for b > 0, without a division where a is within one period of 0..b-1 */
static int64_t wrap(int64_t a, int64_t b)
{
    if (a >= 0) return a < b ? a : (a < 2 * b ? a - b : floor_mod(a, b));
    return a >= -b ? a + b : floor_mod(a, b);
}

static int64_t min64(int64_t a, int64_t b) { return a < b ? a : b; }
static int64_t max64(int64_t a, int64_t b) { return a > b ? a : b; }

/* order[0..n-1] = the vehicles by position, ties in array order (numpy's stable sorts).
 * Positions lie in 0 .. n_cells - 1 (ca_step checks it): a counting sort where the road is
 * not much longer than the vehicles are many (count: n_cells + 1), else a bottom-up merge
 * sort of the indices (tmp: n). Both are stable, so they give the same order. */
static void sort_by_position(const int64_t *pos, int64_t n, int64_t n_cells, int64_t *order,
                             int64_t *tmp, int64_t *count)
{
    if (n_cells <= 16 * n + 64) {
        for (int64_t c = 0; c <= n_cells; c++) count[c] = 0;
        for (int64_t i = 0; i < n; i++) count[pos[i] + 1]++;
        for (int64_t c = 0; c < n_cells; c++) count[c + 1] += count[c];
        for (int64_t i = 0; i < n; i++) order[count[pos[i]]++] = i;
        return;
    }
    for (int64_t i = 0; i < n; i++) order[i] = i;
    int64_t *a = order, *b = tmp;
    for (int64_t width = 1; width < n; width *= 2) {
        for (int64_t lo = 0; lo < n; lo += 2 * width) {
            int64_t mid = min64(lo + width, n), hi = min64(lo + 2 * width, n);
            int64_t i = lo, j = mid, k = lo;
            while (i < mid && j < hi) b[k++] = pos[a[j]] < pos[a[i]] ? a[j++] : a[i++];
            while (i < mid) b[k++] = a[i++];
            while (j < hi) b[k++] = a[j++];
        }
        int64_t *t = a; a = b; b = t;
    }
    if (a != order)
        for (int64_t i = 0; i < n; i++) order[i] = a[i];
}

/* Each lane's vehicles by position (ca.lane_order): the lists of lane 0 then lane 1 in
 * lists[0..n-1], lane l from first[l] to first[l + 1]; then each vehicle's leader (the next
 * in its lane's list; on the ring the last one's is the first, on an open road none: -1) and
 * gap (ca.gaps_ahead). */
static void link_lanes(const ca_t *s, const int64_t *order, int64_t *lists, int64_t first[3],
                       int64_t *leader, int64_t *gap)
{
    const int64_t n = s->n;
    int64_t fill[2] = {0, 0};
    first[0] = 0;
    first[1] = 0;
    for (int64_t i = 0; i < n; i++) first[1] += s->lane[i] == 0;
    first[2] = n;
    for (int64_t k = 0; k < n; k++) {
        int64_t i = order[k], l = s->lane[i];
        lists[first[l] + fill[l]++] = i;
    }
    for (int64_t l = 0; l < s->n_lanes; l++) {
        int64_t a = first[l], b = first[l + 1];
        for (int64_t k = a; k < b; k++) {
            int64_t i = lists[k];
            int64_t j = k + 1 < b ? lists[k + 1] : (s->ring ? lists[a] : -1);
            leader[i] = j;
            if (j < 0) {
                gap[i] = NO_LEADER_GAP;
            } else {
                int64_t raw = s->pos[j] - s->length[j] - s->pos[i];
                gap[i] = s->ring ? wrap(raw, s->n_cells) : raw;
            }
        }
    }
}

/* ca._other_lane_view of one lane: its fronts and lengths by position, unrolled over the ring
 * (fronts - L, fronts, fronts + L), between the sentinels -NO_LEADER_GAP and +NO_LEADER_GAP;
 * returns the entries written (room: 3 m + 2) */
static int64_t lane_view(const ca_t *s, const int64_t *list, int64_t m, int64_t *f, int64_t *ln)
{
    int64_t k = 0;
    f[k] = -NO_LEADER_GAP;
    ln[k++] = 0;
    int64_t copies = (s->ring && m > 0) ? 3 : 1;
    for (int64_t c = 0; c < copies; c++) {
        int64_t shift = copies == 3 ? (c - 1) * s->n_cells : 0;
        for (int64_t q = 0; q < m; q++) {
            f[k] = s->pos[list[q]] + shift;
            ln[k++] = s->length[list[q]];
        }
    }
    f[k] = NO_LEADER_GAP;
    ln[k++] = 0;
    return k;
}

/* first j with f[j] >= key in f[0..n-1], n >= 1, ascending (numpy searchsorted "left"), or
 * n if none; without branches on the data (a conditional move), as the keys are random */
static int64_t lower_bound(const int64_t *f, int64_t n, int64_t key)
{
    const int64_t *base = f;
    while (n > 1) {
        int64_t half = n / 2;
        base = base[half] < key ? base + half : base;
        n -= half;
    }
    return (base - f) + (*base < key);
}

/* Rule 0 (ca._change_lanes): every vehicle decides from the state at the start of the step,
 * then the movers change lane together. u: n draws. */
static void change_lanes(ca_t *s, const double *u, const int64_t *order, int64_t *lists,
                         int64_t *leader, int64_t *gap, int64_t *move, int64_t *f, int64_t *ln)
{
    const int64_t n = s->n;
    int64_t first[3];
    link_lanes(s, order, lists, first, leader, gap);
    /* the views of both lanes, lane 0's first */
    int64_t size0 = lane_view(s, lists, first[1], f, ln);
    int64_t size1 = lane_view(s, lists + first[1], n - first[1], f + size0, ln + size0);
    for (int64_t l = 0; l < 2; l++) {
        /* ca.side_gaps, lane l's vehicles by position: the other lane's first vehicle whose
         * front is at or beyond my rear is the only one that can overlap my cells. The rears
         * of a lane's vehicles ascend (they do not overlap), so that vehicle is found by
         * walking on from the last one's; a binary search where they do not. */
        const int64_t *fo = l == 1 ? f : f + size0, *lo = l == 1 ? ln : ln + size0;
        int64_t size = l == 1 ? size0 : size1, j = 0, last = -NO_LEADER_GAP;
        for (int64_t k = first[l]; k < first[l + 1]; k++) {
            int64_t i = lists[k];
            int64_t p = s->pos[i], rear = p - s->length[i] + 1;
            if (rear < last) {
                j = lower_bound(fo, size, rear);
            } else {
                while (fo[j] < rear) j++; /* stops at the sentinel +NO_LEADER_GAP */
            }
            last = rear;
            int free = fo[j] - lo[j] + 1 > p;
            int64_t ahead = min64(fo[j] - lo[j] - p, NO_LEADER_GAP);
            int64_t back = min64(rear - 1 - fo[j - 1], NO_LEADER_GAP);
            int64_t look = s->vel[i] + 1;
            int want = gap[i] < look && ahead > look;
            int safe = free && back >= s->safe_back_gap;
            move[i] = want && safe && u[i] < s->p_change;
        }
    }
    int64_t moved = 0;
    for (int64_t i = 0; i < n; i++) {
        if (move[i]) {
            s->lane[i] = 1 - s->lane[i];
            moved++;
        }
    }
    s->n_lane_changes += moved;
}

/* Rules 1-4 (ca._update_speeds) from the speeds at the start of the step; u3, u4: n draws
 * each, or NULL where the rule is off. */
static void update_speeds(ca_t *s, const double *u3, const double *u4, const int64_t *order,
                          int64_t *lists, int64_t *leader, int64_t *gap, int64_t *v_new)
{
    const int64_t n = s->n;
    int64_t first[3];
    link_lanes(s, order, lists, first, leader, gap);
    for (int64_t i = 0; i < n; i++) {
        int64_t v_old = s->vel[i];
        int64_t v = min64(min64(v_old + 1, s->vmax[i]), gap[i]);
        if (u3) {
            /* eq. 21's next-nearest term: the same double operations as numpy */
            int64_t second = leader[i] >= 0 ? leader[leader[i]] : -1;
            int64_t v2 = second >= 0 ? s->vel[second] : v_old;
            double drop = s->kappa * (double)(v_old - v2);
            if (drop < 0.0) drop = 0.0; /* np.maximum(drop, 0.0); NaN stays NaN */
            if (drop < 0x1p62) {
                double whole = floor(drop);
                int64_t dec = (int64_t)whole + (u3[i] < drop - whole);
                v = max64(v - dec, 0);
            } else {
                /* a drop beyond any speed (or NaN, from an absurd kappa): numpy's int64
                 * conversion then wraps, and its maximum with 0 gives 0 as here */
                v = 0;
            }
        }
        if (u4 && u4[i] < s->p_slow) v = max64(v - 1, 0);
        v_new[i] = v;
    }
    for (int64_t i = 0; i < n; i++) s->vel[i] = v_new[i];
}

/* ca._exit_and_arrive: vehicles past the end leave; each lane's queue takes this step's
 * arrival (u: n_lanes draws), and its first vehicle enters if the entrance is free. */
static int64_t exit_and_arrive(ca_t *s, const double *u)
{
    int64_t kept = 0;
    for (int64_t i = 0; i < s->n; i++) {
        if (s->pos[i] >= s->n_cells) continue;
        if (kept != i) {
            s->pos[kept] = s->pos[i];
            s->vel[kept] = s->vel[i];
            s->lane[kept] = s->lane[i];
            s->vtype[kept] = s->vtype[i];
            s->length[kept] = s->length[i];
            s->vmax[kept] = s->vmax[i];
            s->vid[kept] = s->vid[i];
            s->start[kept] = s->start[i];
            s->odo[kept] = s->odo[i];
        }
        kept++;
    }
    s->n = kept;
    for (int64_t l = 0; l < s->n_lanes; l++) s->queue[l] += u[l] < s->arrival_prob;
    for (int64_t l = 0; l < s->n_lanes; l++) {
        if (s->queue[l] == 0) continue;
        int64_t t = s->queue_type[l];
        if (t < 1 || t > 3) return CA_NO_TYPE;
        int64_t ln = s->lengths[t - 1], vmax = s->vmaxes[t - 1];
        int64_t first_rear = NO_LEADER_GAP;
        for (int64_t i = 0; i < s->n; i++)
            if (s->lane[i] == l) first_rear = min64(first_rear, s->pos[i] - s->length[i] + 1);
        if (first_rear <= ln - 1) continue; /* entrance blocked: the arrival waits */
        if (s->n >= s->cap) return CA_NO_ROOM;
        int64_t front = ln - 1, k = s->n++;
        s->pos[k] = front;
        s->vel[k] = min64(vmax, first_rear - front - 1);
        s->lane[k] = l;
        s->vtype[k] = t;
        s->length[k] = ln;
        s->vmax[k] = vmax;
        s->vid[k] = s->next_vid++;
        s->start[k] = front;
        s->odo[k] = 0;
        s->queue[l] -= 1;
        s->queue_type[l] = 0;
    }
    return 0;
}

/* The doubles one step draws with n vehicles at its start. */
static int64_t ca_draws(const ca_t *s, int64_t n)
{
    int64_t rules = n > 0 ? (s->lane_change + (s->kappa > 0.0) + (s->p_slow > 0.0)) : 0;
    return rules * n + (s->ring ? 0 : s->n_lanes);
}

/* One step (ca.numpy_step) with the draws u (ca_draws(s, s->n) of them). */
static int64_t ca_step(ca_t *s, const double *u)
{
    const int64_t n = s->n, cap = s->cap;
    if (!s->ring && n + s->n_lanes > cap) return CA_NO_ROOM;
    for (int64_t i = 0; i < n; i++) {
        if (s->lane[i] < 0 || s->lane[i] >= s->n_lanes) return CA_BAD_LANE;
        /* on the road, the lane views' binary search stays between their sentinels */
        int64_t p = s->pos[i], rear = p - s->length[i] + 1;
        if (p >= s->n_cells || (s->ring ? p < 0 : rear < 0)) return CA_BAD_POSITION;
    }
    int64_t *order = s->scratch, *tmp = order + cap, *lists = tmp + cap;
    int64_t *leader = lists + cap, *gap = leader + cap, *work = gap + cap;
    int64_t *f = work + cap, *ln = f + 3 * cap + 4, *count = ln + 3 * cap + 4;
    if (n > 0) {
        sort_by_position(s->pos, n, s->n_cells, order, tmp, count); /* until the move */
        if (s->lane_change) {
            change_lanes(s, u, order, lists, leader, gap, work, f, ln);
            u += n;
        }
        const double *u3 = NULL, *u4 = NULL;
        if (s->kappa > 0.0) {
            u3 = u;
            u += n;
        }
        if (s->p_slow > 0.0) {
            u4 = u;
            u += n;
        }
        update_speeds(s, u3, u4, order, lists, leader, gap, work);
        for (int64_t i = 0; i < n; i++) {
            s->pos[i] += s->vel[i];
            s->odo[i] += s->vel[i];
            if (s->ring) s->pos[i] = wrap(s->pos[i], s->n_cells);
        }
    }
    if (!s->ring) {
        int64_t err = exit_and_arrive(s, u);
        if (err) return err;
    }
    s->step += 1;
    return 0;
}

/* Run `steps` steps; u holds their draws one step after the other (on a ring n does not
 * change, so that is steps * ca_draws(s, n); an open road runs one step per call, as the
 * types of its arrivals are drawn between steps). Returns 0, or a CA_* error code (the
 * state is then that of the failed step's start only for CA_NO_ROOM and CA_BAD_LANE). */
int64_t ca_run(ca_t *s, const double *u, int64_t steps)
{
    for (int64_t k = 0; k < steps; k++) {
        int64_t draws = ca_draws(s, s->n);
        int64_t err = ca_step(s, u);
        if (err) return err;
        u += draws;
    }
    return 0;
}
