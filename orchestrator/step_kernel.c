/* The master's plain Gauss-Seidel step (orchestrator/master.py, CoSimulation._fast_step),
 * compiled: the same FMI 2.0 calls in the same order, made from C on the FMUs' own function
 * pointers, so that no Python frame, numpy call or ctypes conversion runs between two calls.
 * orchestrator/compiled_step.py builds the program (one vbi_node per instance, in step order)
 * from the master's; the Python step stays the definition and the tests' reference
 * (tests/exchange/test_compiled_step.py: the same recorded values, bit for bit).
 *
 * Per instance: each input batch gathered from the shared output array of its type (scaled
 * and shifted for Real where a connection asks for it) and set unless it equals the values
 * set last (inputs keep their values in FMI); doStep(t, h); for a feed-through instance whose
 * sources all came before, its inputs set again at t + h; each output batch got straight into
 * its slice of the shared array. The time spent on each instance adds up in its `seconds`.
 *
 * A call that returns more than fmi2Warning, or a get after which the instance has logged an
 * error, stops the step at once and says where in *stop; Python then raises exactly what the
 * Python step raises there (orchestrator/fmu.py's FmuInstance has the status handling).
 */
#define _POSIX_C_SOURCE 199309L /* clock_gettime under -std=c99 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>
#include <time.h>

typedef int (*vbi_set_fn)(void *component, const unsigned int *vr, size_t n, const void *values);
typedef int (*vbi_get_fn)(void *component, const unsigned int *vr, size_t n, void *values);
typedef int (*vbi_step_fn)(void *component, double t, double h, int no_set_prior_state);

typedef struct {
    vbi_set_fn set;         /* fmi2SetReal, fmi2SetInteger or fmi2SetBoolean */
    const unsigned int *vr; /* n value references */
    int64_t n;
    int real;               /* 1: double values (Real), 0: 32-bit int (Integer, Boolean) */
    const void *source;     /* the shared output array of the type */
    const int64_t *gather;  /* n positions in source */
    const double *factor;   /* n factors and offsets (Real), or NULL for the identity */
    const double *offset;
    void *values;           /* n: the values set (the batch's array) */
    void *sent;             /* n: the values set last */
    int32_t *sent_valid;    /* 1 while `sent` holds them; 0: set at the next call */
    int64_t sets;           /* the sets made (benchmarks count them) */
} vbi_input;

typedef struct {
    vbi_get_fn get;
    const unsigned int *vr;
    int64_t n;
    void *values;           /* n: a slice of the shared output array */
} vbi_output;

typedef struct {
    void *component;
    vbi_step_fn do_step;
    int64_t n_inputs, n_outputs;
    vbi_input *inputs;
    vbi_output *outputs;
    int32_t settle;                /* set the inputs again after the step */
    const int32_t *errors_logged;  /* how many errors the instance has logged so far */
    double seconds;                /* time spent on the instance, s (the clock's) */
} vbi_node;

/* where a step stopped: call 1 a set, 2 doStep, 3 a get, 4 a get after which an error was
 * logged; index is the batch's among the node's inputs or outputs, at the time of the call */
typedef struct {
    int64_t node, call, index, status;
    double at;
} vbi_stop;

static double vbi_clock(int clock_id)
{
    struct timespec ts;
    clock_gettime((clockid_t)clock_id, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* gather, scale and set one input batch; the status of the set (0 when skipped) */
static int vbi_put(void *component, vbi_input *in)
{
    size_t bytes;
    if (in->n == 0) return 0;
    if (in->real) {
        const double *src = (const double *)in->source;
        double *v = (double *)in->values;
        for (int64_t k = 0; k < in->n; k++) v[k] = src[in->gather[k]];
        if (in->factor != NULL)
            for (int64_t k = 0; k < in->n; k++) {
                v[k] *= in->factor[k]; /* as numpy: values *= factor; values += offset */
                v[k] += in->offset[k];
            }
        bytes = (size_t)in->n * sizeof(double);
    } else {
        const int32_t *src = (const int32_t *)in->source;
        int32_t *v = (int32_t *)in->values;
        for (int64_t k = 0; k < in->n; k++) v[k] = src[in->gather[k]];
        bytes = (size_t)in->n * sizeof(int32_t);
    }
    if (*in->sent_valid && memcmp(in->values, in->sent, bytes) == 0) return 0;
    memcpy(in->sent, in->values, bytes);
    *in->sent_valid = 1;
    in->sets++;
    int status = in->set(component, in->vr, (size_t)in->n, in->values);
    if (status > 1) *in->sent_valid = 0;
    return status;
}

static int vbi_put_all(vbi_node *node, int64_t which, double at, vbi_stop *stop)
{
    for (int64_t k = 0; k < node->n_inputs; k++) {
        int status = vbi_put(node->component, &node->inputs[k]);
        if (status > 1) {
            stop->node = which, stop->call = 1, stop->index = k, stop->status = status;
            stop->at = at;
            return 1;
        }
    }
    return 0;
}

/* One communication step from t of length h over the n nodes: 0; 1 with *stop filled; 2 when
 * the sum of the n_real shared Real outputs is not finite (one of them may not be: the master
 * looks for it, as after its Python step). */
int vbi_step(vbi_node *nodes, int64_t n, double t, double h, int clock_id, vbi_stop *stop,
             const double *shared_real, int64_t n_real)
{
    double end = t + h, clock = vbi_clock(clock_id);
    for (int64_t i = 0; i < n; i++) {
        vbi_node *node = &nodes[i];
        int failed = vbi_put_all(node, i, t, stop);
        if (!failed) {
            int status = node->do_step(node->component, t, h, 1);
            if (status > 1) {
                stop->node = i, stop->call = 2, stop->index = 0, stop->status = status;
                stop->at = t;
                failed = 1;
            }
        }
        if (!failed && node->settle) failed = vbi_put_all(node, i, end, stop);
        for (int64_t k = 0; !failed && k < node->n_outputs; k++) {
            vbi_output *out = &node->outputs[k];
            if (out->n == 0) continue;
            int32_t logged = *node->errors_logged;
            int status = out->get(node->component, out->vr, (size_t)out->n, out->values);
            if (status > 1 || *node->errors_logged != logged) {
                stop->node = i, stop->call = status > 1 ? 3 : 4, stop->index = k;
                stop->status = status, stop->at = end;
                failed = 1;
            }
        }
        double now = vbi_clock(clock_id);
        node->seconds += now - clock;
        clock = now;
        if (failed) return 1;
    }
    double sum[4] = {0.0, 0.0, 0.0, 0.0}; /* four sums in flight: a long chain waits on each add */
    int64_t k = 0;
    for (; k + 4 <= n_real; k += 4)
        for (int j = 0; j < 4; j++) sum[j] += shared_real[k + j];
    for (; k < n_real; k++) sum[0] += shared_real[k];
    return isfinite((sum[0] + sum[1]) + (sum[2] + sum[3])) ? 0 : 2;
}

/* The seconds one clock reading takes, over `reads` readings (benchmarks take it off). */
double vbi_clock_cost(int clock_id, int64_t reads)
{
    double start = vbi_clock(clock_id), last = start;
    for (int64_t k = 0; k < reads; k++) last = vbi_clock(clock_id);
    return (last - start) / (double)(reads > 0 ? reads : 1);
}

/* one recorded batch: got into its own values, then copied into its columns of a row */
typedef struct {
    int64_t node;           /* the instance's node (its clock and component) */
    vbi_get_fn get;
    const unsigned int *vr;
    int64_t n;
    int real;
    void *values;           /* n: the batch's array */
    int64_t column;         /* its first column in the row */
} vbi_reading;

/* One recorded row (CoSimulation's _Block.sample): 0, or 1 with *stop filled (call 3 or 4,
 * index the reading's). The time of each reading adds up in its node's seconds. */
int vbi_sample(const vbi_reading *readings, int64_t n, double *row, vbi_node *nodes,
               double at, int clock_id, vbi_stop *stop)
{
    double clock = vbi_clock(clock_id);
    for (int64_t k = 0; k < n; k++) {
        const vbi_reading *r = &readings[k];
        vbi_node *node = &nodes[r->node];
        int32_t logged = *node->errors_logged;
        int status = r->n ? r->get(node->component, r->vr, (size_t)r->n, r->values) : 0;
        if (status > 1 || *node->errors_logged != logged) {
            stop->node = r->node, stop->call = status > 1 ? 3 : 4, stop->index = k;
            stop->status = status, stop->at = at;
            return 1;
        }
        if (r->real)
            memcpy(row + r->column, r->values, (size_t)r->n * sizeof(double));
        else
            for (int64_t j = 0; j < r->n; j++)
                row[r->column + j] = (double)((const int32_t *)r->values)[j];
        double now = vbi_clock(clock_id);
        node->seconds += now - clock;
        clock = now;
    }
    return 0;
}
