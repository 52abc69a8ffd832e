/*
 * hexbridge.model._entropy: the pattern-map entropy tracker's bookkeeping in C
 * (hexbridge.model.entropy.EntropyTracker.update with check=False). Plain numeric
 * code like the rest of the model core: nothing here knows of SUMO.
 *
 * One update of a tracker is two calls around one numpy call:
 *
 *   stage(T, state, cells, P, L, totals) -> changed cells (a list)
 *       the cells whose rows of T differ from the tracker's state (every cell in
 *       `cells` when it is given), their rows copied into the state, and for the
 *       k-th of them: totals[k] = sum of its 36 counts, P[k] = p = counts / (total
 *       or 1 when the total is 0), L[k] = p where p > 0, else 1;
 *   numpy.log(L[:m], out=G[:m])   (in Python: numpy's own log, so numpy's bits);
 *   commit(P, G, totals, changed, log_base, h, total) -> (entropy, weighted)
 *       each changed cell's entropy h = max(-sum(p > 0 ? p * log p : 0) / log_base, 0)
 *       and total written into the tracker's arrays, and the two sums over all
 *       cells: sum(h) and sum(total * h).
 *
 * Same floats as the numpy code of hexbridge/model/entropy.py (_cell_entropy and the
 * sums of EntropyTracker.update), for any finite counts >= 0: the same operations on
 * the same values, and every sum in numpy's own order (numpy's pairwise summation,
 * pairwise_sum below, started from 0.0 as numpy's add.reduce starts from its
 * identity). The one difference numpy could see is the sign of a zero entropy
 * (np.maximum(-0.0, 0.0) is +0.0 here, as in numpy), which no sum shows: 0.0 + -0.0
 * is 0.0. tests/test_entropy.py compares both paths bit for bit. setup.py compiles
 * with -ffp-contract=off: no fused multiply-add.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define PAIRS 36

/* numpy's pairwise summation of n doubles a[0], a[stride], ... (numpy's
 * DOUBLE_pairwise_sum: below 8 a plain loop, up to 128 eight accumulators and the
 * rest one by one, above that the two halves, split at a multiple of 8) */
static double pairwise_sum(const double *a, Py_ssize_t n, Py_ssize_t stride)
{
    if (n < 8) {
        double res = -0.0;
        Py_ssize_t i;
        for (i = 0; i < n; i++)
            res += a[i * stride];
        return res;
    }
    if (n <= 128) {
        double r[8], res;
        Py_ssize_t i;
        int j;
        for (j = 0; j < 8; j++)
            r[j] = a[j * stride];
        for (i = 8; i < n - (n % 8); i += 8)
            for (j = 0; j < 8; j++)
                r[j] += a[(i + j) * stride];
        res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for (; i < n; i++)
            res += a[i * stride];
        return res;
    } else {
        Py_ssize_t n2 = n / 2;
        n2 -= n2 % 8;
        return pairwise_sum(a, n2, stride) + pairwise_sum(a + n2 * stride, n - n2, stride);
    }
}

/* what numpy's sum() of the n values gives: the identity 0.0 plus their pairwise sum */
static double numpy_sum(const double *a, Py_ssize_t n)
{
    return 0.0 + pairwise_sum(a, n, 1);
}

static int get_doubles(PyObject *obj, Py_buffer *view, int writable, const char *name)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) < 0)
        return -1;
    if (view->itemsize != 8 || !view->format || view->format[0] != 'd'
        || view->format[1] != '\0') {
        PyErr_Format(PyExc_ValueError, "%s must be a contiguous float64 array", name);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

static void release(Py_buffer *b, int n)
{
    while (n-- > 0)
        PyBuffer_Release(&b[n]);
}

/* the k-th changed cell's row: copied into the state, its total, p and log input */
static void stage_row(const double *row, double *state_row, double *p, double *l,
                      double *total)
{
    double t, safe;
    int m;
    memcpy(state_row, row, PAIRS * sizeof(double));
    t = numpy_sum(row, PAIRS);
    safe = t > 0 ? t : 1.0;
    for (m = 0; m < PAIRS; m++) {
        p[m] = row[m] / safe;
        l[m] = p[m] > 0 ? p[m] : 1.0;
    }
    *total = t;
}

PyDoc_STRVAR(stage_doc,
"stage(T, state, cells, P, L, totals) -> list of the changed cells\n"
"\n"
"T and state: float64 arrays of n * 36 counts (the map, the tracker's last one);\n"
"cells: the cells that may have changed (a sequence of ints), or None to compare T\n"
"with state; P, L: writable float64 arrays of n * 36, totals of n. See the module\n"
"docstring.");

static PyObject *stage(PyObject *self, PyObject *args)
{
    PyObject *o_t, *o_state, *o_cells, *o_p, *o_l, *o_tot, *out = NULL, *seq = NULL;
    unsigned char *seen = NULL;
    Py_buffer b[5];
    Py_ssize_t n, k, c, m = 0;
    (void)self;

    if (!PyArg_ParseTuple(args, "OOOOOO:stage", &o_t, &o_state, &o_cells, &o_p, &o_l, &o_tot))
        return NULL;
    if (get_doubles(o_t, &b[0], 0, "T") < 0)
        return NULL;
    if (get_doubles(o_state, &b[1], 1, "state") < 0) {
        release(b, 1);
        return NULL;
    }
    if (get_doubles(o_p, &b[2], 1, "P") < 0) {
        release(b, 2);
        return NULL;
    }
    if (get_doubles(o_l, &b[3], 1, "L") < 0) {
        release(b, 3);
        return NULL;
    }
    if (get_doubles(o_tot, &b[4], 1, "totals") < 0) {
        release(b, 4);
        return NULL;
    }
    n = b[0].len / 8 / PAIRS;
    if (b[0].len != n * PAIRS * 8 || b[1].len != b[0].len || b[2].len != b[0].len
        || b[3].len != b[0].len || b[4].len != n * 8) {
        PyErr_SetString(PyExc_ValueError, "T, state, P and L must hold n * 36 values, "
                        "totals n");
        goto done;
    }
    if (!(out = PyList_New(0)))
        goto done;
    {
        const double *t = b[0].buf;
        double *state = b[1].buf, *p = b[2].buf, *l = b[3].buf, *tot = b[4].buf;
        Py_ssize_t n_cand = n;
        if (o_cells != Py_None) {
            if (!(seq = PySequence_Fast(o_cells, "cells must be a sequence of cells")))
                goto fail;
            n_cand = PySequence_Fast_GET_SIZE(seq);
            if (!(seen = calloc((size_t)(n > 0 ? n : 1), 1))) {
                PyErr_NoMemory();
                goto fail;
            }
        }
        for (k = 0; k < n_cand; k++) {
            if (seq) {
                c = PyNumber_AsSsize_t(PySequence_Fast_GET_ITEM(seq, k), PyExc_IndexError);
                if (c == -1 && PyErr_Occurred())
                    goto fail;
                if (c < 0 || c >= n) {
                    PyErr_Format(PyExc_IndexError, "cell %zd is not in 0..%zd", c, n - 1);
                    goto fail;
                }
                if (seen[c])  /* a cell named twice: staged once */
                    continue;
                seen[c] = 1;
            } else {
                int differs = 0, j;
                c = k;
                for (j = 0; j < PAIRS && !differs; j++)
                    differs = t[c * PAIRS + j] != state[c * PAIRS + j];
                if (!differs)
                    continue;
            }
            {
                PyObject *ci = PyLong_FromSsize_t(c);
                if (!ci || PyList_Append(out, ci) < 0) {
                    Py_XDECREF(ci);
                    goto fail;
                }
                Py_DECREF(ci);
            }
            stage_row(t + c * PAIRS, state + c * PAIRS, p + m * PAIRS, l + m * PAIRS, tot + m);
            m++;
        }
    }
    goto done;
fail:
    Py_CLEAR(out);
done:
    free(seen);
    Py_XDECREF(seq);
    release(b, 5);
    return out;
}

PyDoc_STRVAR(commit_doc,
"commit(P, G, totals, changed, log_base, h, total) -> (entropy, weighted)\n"
"\n"
"P: the stage's p rows, G: numpy.log of its L rows, totals: its totals, changed: its\n"
"list; h and total: the tracker's (n,) float64 arrays, written. See the module\n"
"docstring.");

static PyObject *commit(PyObject *self, PyObject *args)
{
    PyObject *o_p, *o_g, *o_tot, *o_changed, *o_h, *o_total, *result = NULL;
    double log_base;
    Py_buffer b[5];
    Py_ssize_t n, m, k;
    (void)self;

    if (!PyArg_ParseTuple(args, "OOOO!dOO:commit", &o_p, &o_g, &o_tot, &PyList_Type,
                          &o_changed, &log_base, &o_h, &o_total))
        return NULL;
    if (get_doubles(o_p, &b[0], 0, "P") < 0)
        return NULL;
    if (get_doubles(o_g, &b[1], 0, "G") < 0) {
        release(b, 1);
        return NULL;
    }
    if (get_doubles(o_tot, &b[2], 0, "totals") < 0) {
        release(b, 2);
        return NULL;
    }
    if (get_doubles(o_h, &b[3], 1, "h") < 0) {
        release(b, 3);
        return NULL;
    }
    if (get_doubles(o_total, &b[4], 1, "total") < 0) {
        release(b, 4);
        return NULL;
    }
    n = b[3].len / 8;
    m = PyList_GET_SIZE(o_changed);
    if (b[4].len != n * 8 || b[0].len != n * PAIRS * 8 || b[1].len != b[0].len
        || b[2].len != n * 8 || m > n) {
        PyErr_SetString(PyExc_ValueError, "P and G must hold n * 36 values, totals, h and "
                        "total n, and changed at most n cells");
        goto done;
    }
    {
        const double *p = b[0].buf, *g = b[1].buf, *tot = b[2].buf;
        double *h = b[3].buf, *total = b[4].buf, terms[PAIRS], *w;
        for (k = 0; k < m; k++) {
            Py_ssize_t c = PyLong_AsSsize_t(PyList_GET_ITEM(o_changed, k));
            double hk;
            int j;
            if (c < 0 || c >= n) {
                if (!PyErr_Occurred())
                    PyErr_Format(PyExc_IndexError, "cell %zd is not in 0..%zd", c, n - 1);
                goto done;
            }
            for (j = 0; j < PAIRS; j++) {
                double pj = p[k * PAIRS + j];
                terms[j] = pj > 0 ? pj * g[k * PAIRS + j] : 0.0;
            }
            hk = -numpy_sum(terms, PAIRS);
            hk /= log_base;
            h[c] = (hk > 0.0 || hk != hk) ? hk : 0.0;  /* np.maximum(h, 0.0) */
            total[c] = tot[k];
        }
        if (!(w = malloc((size_t)(n > 0 ? n : 1) * sizeof(double)))) {
            PyErr_NoMemory();
            goto done;
        }
        for (k = 0; k < n; k++)
            w[k] = total[k] * h[k];
        result = Py_BuildValue("(dd)", numpy_sum(h, n), numpy_sum(w, n));
        free(w);
    }
done:
    release(b, 5);
    return result;
}

static PyMethodDef module_methods[] = {
    {"stage", stage, METH_VARARGS, stage_doc},
    {"commit", commit, METH_VARARGS, commit_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_entropy",
    "The entropy tracker's bookkeeping in C (numpy's floats, numpy's log).", -1,
    module_methods,
};

PyMODINIT_FUNC PyInit__entropy(void)
{
    return PyModule_Create(&module);
}
