/* TypesC: one input, one output and one parameter of every FMI 2.0 type, to connect, record and
 * set what is not Real. At the end of its k-th step (k = 0 after initialisation), from the
 * inputs it held over the step:
 *
 *   n = n_in + offset + k                      Integer
 *   b = b_in XOR invert XOR (k odd)            Boolean
 *   s = prefix + "<k>[" + s_in + "]"           String (e.g. "a2[b1[]]"), at most 255 bytes
 *   r = r_in + k                               Real
 *   level_out = level                          Enumeration (1 low, 2 high)
 *
 * No output depends on an input within a step (ModelStructure: no feed-through).
 */
#include <math.h>

#define MODEL_GUID "{6f1a3c2e-vbi-types-c-0001}"
#define N_REAL 2
#define N_INTEGER 6
#define N_BOOLEAN 3
#define N_STRING 3

enum { R_IN, R };
enum { OFFSET, N_IN, N, K, LEVEL, LEVEL_OUT };
enum { INVERT, B_IN, B };
enum { PREFIX, S_IN, S };

#include "fmi2_glue.h"

static void model_defaults(Model *m) {
    memset(m, 0, sizeof *m);
    m->i[LEVEL] = m->i[LEVEL_OUT] = 1;
}

static void compute(Model *m) {
    int k = m->i[K];
    char text[2 * 256 + 16]; /* prefix, k, s_in: cut to 255 characters in s */
    m->i[N] = m->i[N_IN] + m->i[OFFSET] + k;
    m->b[B] = (m->b[B_IN] != 0) ^ (m->b[INVERT] != 0) ^ (k % 2 == 1);
    snprintf(text, sizeof text, "%s%d[%s]", m->s[PREFIX], k, m->s[S_IN]);
    memcpy(m->s[S], text, 255);
    m->s[S][255] = '\0';
    m->r[R] = m->r[R_IN] + k;
    m->i[LEVEL_OUT] = m->i[LEVEL];
}

static const char *model_initialize(Model *m) {
    if (m->i[LEVEL] != 1 && m->i[LEVEL] != 2) {
        return model_error(m, "TypesC: level = %d must be 1 or 2", m->i[LEVEL]);
    }
    m->i[K] = 0;
    compute(m);
    return NULL;
}

static void model_outputs(Model *m) { (void)m; }

static const char *model_step(Model *m, double t, double h) {
    (void)t, (void)h;
    m->i[K] += 1;
    compute(m);
    return NULL;
}
