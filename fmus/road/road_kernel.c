/* The road query of fmus/road/model.py, compiled: the arithmetic of RoadModel.query (its numpy
 * code is the definition and the tests' reference; tests/unit/test_road_kernel.py checks that
 * the two agree to round-off).
 *
 * One road profile is a road_profile_t: RoadModel's tables, owned by Python (numpy arrays),
 * only pointed at here. The query is a plain function of (profile, points) that keeps no state
 * of its own, so that one call can serve any number of wheels:
 *
 *   int road_point(const road_profile_t *p, double x, double y, double *r, double *drdx);
 *   int64_t road_query(const road_profile_t *p, int64_t n, const double *x, const double *y,
 *                      double *r, double *drdx);
 *
 * A kernel that steps many vehicles at once (a fleet) declares the same road_profile_t and
 * calls road_query for all its wheels in one go, through a function pointer taken from this
 * library (fmus/road/kernel.py: RoadKernel.query_address and profile_address give both
 * addresses); several profiles (roads, years) are several structs. road_points is the Road
 * FMU's entry: the same query on fixed arrays named in a road_points_t, one argument per step.
 *
 * Units SI: x, y, x0, dx in m; r in m; dr/dx dimensionless.
 */
#include <math.h>
#include <stdint.h>

typedef struct {
    int64_t n_lines;            /* T: profile lines (wheel tracks, lane centres) */
    int64_t n_cells;            /* grid intervals per line (grid points - 1), >= 1 */
    double x0, dx;              /* grid origin and step, m */
    /* (T, n_cells, 4), row-major: on interval i of line l, r = c0 + c1 t + c2 t^2 + c3 t^3
     * with t = (x - x0)/dx - i in [0, 1] (the cubic Hermite interpolant of the grid) */
    const double *cubics;
    const double *y_sorted;     /* (T,) lateral positions of the lines, ascending, m */
    const double *inverse_gaps; /* (T,) 1/(gap to the next line), 0 for the last, 1/m */
    const int64_t *order;       /* (T,) the line (block of cubics) at each sorted position */
    int64_t nearest;            /* across the lines: 0 interpolate linearly in y, 1 nearest */
} road_profile_t;

typedef struct {
    const road_profile_t *profile;
    int64_t n;          /* points */
    const double *x, *y; /* (n,) query points, m */
    double *r, *drdx;   /* (n,) results: elevation (m) and slope (1) */
} road_points_t;

static double clip(double v, double lo, double hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

/* r (m) and dr/dx (1) at one finite point (x, y); returns 1 if x is off the grid
 * [x0, x0 + n_cells dx], where the end value holds with zero slope, else 0.
 * As RoadModel.query: along x the interval's cubic; across, the two lines either side of y
 * (the outermost line beyond them) blend the cubics' coefficients with weights linear in y
 * (or 0/1 for the nearest line). */
int road_point(const road_profile_t *p, double x, double y, double *r, double *drdx)
{
    const int64_t n_cells = p->n_cells, last = p->n_lines - 1;
    double u = (x - p->x0) / p->dx;
    int outside = !(u >= 0.0 && u <= (double)n_cells);
    if (outside) u = clip(u, 0.0, (double)n_cells);
    int64_t i = (int64_t)u; /* u >= 0: truncation is the floor */
    if (i > n_cells - 1) i = n_cells - 1;
    double t = u - (double)i;

    /* the last line at or left of y (numpy: searchsorted(y_sorted, y, "right") - 1) */
    const double *ys = p->y_sorted;
    int64_t lo = 0, hi = p->n_lines;
    while (lo < hi) {
        int64_t mid = (lo + hi) / 2;
        if (ys[mid] <= y) lo = mid + 1; else hi = mid;
    }
    int64_t j = lo - 1;
    if (j < 0) j = 0;
    if (j > last) j = last;
    double frac = clip((y - ys[j]) * p->inverse_gaps[j], 0.0, 1.0);
    if (p->nearest) frac = frac >= 0.5 ? 1.0 : 0.0;
    double wa = 1.0 - frac;
    const double *ca = p->cubics + 4 * (p->order[j] * n_cells + i);
    const double *cb = p->cubics + 4 * (p->order[j < last ? j + 1 : last] * n_cells + i);
    double c0 = cb[0] + wa * (ca[0] - cb[0]);
    double c1 = cb[1] + wa * (ca[1] - cb[1]);
    double c2 = cb[2] + wa * (ca[2] - cb[2]);
    double c3 = cb[3] + wa * (ca[3] - cb[3]);
    *r = c0 + t * (c1 + t * (c2 + t * c3));
    *drdx = outside ? 0.0 : (c1 + t * (2.0 * c2 + t * (3.0 * c3))) / p->dx;
    return outside;
}

/* n points; returns how many were off the grid, or -1 - k if point k is the first whose x or
 * y is not finite (then nothing is written: the caller names the point in its error). */
int64_t road_query(const road_profile_t *p, int64_t n, const double *x, const double *y,
                   double *r, double *drdx)
{
    for (int64_t k = 0; k < n; k++)
        if (!isfinite(x[k]) || !isfinite(y[k])) return -1 - k;
    int64_t off = 0;
    for (int64_t k = 0; k < n; k++) off += road_point(p, x[k], y[k], r + k, drdx + k);
    return off;
}

int64_t road_points(const road_points_t *q)
{
    return road_query(q->profile, q->n, q->x, q->y, q->r, q->drdx);
}
