/*
 * hexbridge._dijkstra: the router's Dijkstra search, compiled.
 *
 * One function, search(), runs Dijkstra from one source over a CSR graph whose
 * arc weights are read straight from the router's cost array, and stops as soon
 * as every requested target node is settled.
 *
 * Which of two equal-cost paths comes out depends on the order in which nodes of
 * equal distance are settled, so results for a seed depend on it. This search
 * settles in increasing distance and, at equal distance, in decreasing node
 * index; a node's predecessor is the first settled node that gave it its final
 * distance (relaxation on strict improvement only). That is what
 * scipy.sparse.csgraph.dijkstra does since it moved to a std::priority_queue of
 * (-distance, node) pairs (the scipy releases this project installs; older ones
 * used a Fibonacci heap with another tie order), so this search and the scipy
 * one return the same distances and predecessors:
 * tests/test_router_compiled.py compares them on graphs full of ties.
 *
 * Stopping early changes nothing for the nodes that are read: a settled node's
 * distance and predecessor are final, its predecessor was settled before it, and
 * every step up to that moment is the step the full search makes.
 *
 * Arc weights: CSR position k of row v has the weight costs[order[k]], or +inf
 * when v is a state of an excluded cell (v < 6 * n_cells and v / 6 excluded); the
 * router's graph is the transposed one, so that blocks every arc into the cell.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define NO_PRED (-9999)

/* Queue entries (distance, node). Popped in increasing distance, equal distances
 * in decreasing node index: the order of scipy's std::priority_queue of
 * (-distance, node) pairs. Entries are pushed only on a strict improvement, so
 * no two are equal and the pop order is total: any correct heap gives it. */
typedef struct {
    double d;
    int v;
} qentry;

static int before(const qentry *a, const qentry *b)
{
    return a->d < b->d || (a->d == b->d && a->v > b->v);
}

static void q_push(qentry *q, Py_ssize_t *size, double d, int v)
{
    Py_ssize_t k = (*size)++;
    while (k > 0) {
        Py_ssize_t parent = (k - 1) / 2;
        qentry e = {d, v};
        if (!before(&e, &q[parent]))
            break;
        q[k] = q[parent];
        k = parent;
    }
    q[k].d = d;
    q[k].v = v;
}

static qentry q_pop(qentry *q, Py_ssize_t *size)
{
    qentry top = q[0], last = q[--(*size)];
    Py_ssize_t k = 0, n = *size;
    for (;;) {
        Py_ssize_t c = 2 * k + 1;
        if (c >= n)
            break;
        if (c + 1 < n && before(&q[c + 1], &q[c]))
            c++;
        if (!before(&q[c], &last))
            break;
        q[k] = q[c];
        k = c;
    }
    if (n > 0)
        q[k] = last;
    return top;
}

static int get_buffer(PyObject *obj, Py_buffer *view, int writable, const char *name,
                      Py_ssize_t itemsize, const char *kinds)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) < 0)
        return -1;
    if (view->itemsize != itemsize || !view->format || !strchr(kinds, view->format[0])
        || view->format[1] != '\0') {
        PyErr_Format(PyExc_ValueError, "%s must be a contiguous array of %zd-byte items (%s)",
                     name, itemsize, kinds);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

PyDoc_STRVAR(search_doc,
"search(costs, order, indices, indptr, n_cells, excluded, source, targets, dist, pred)\n"
"\n"
"Dijkstra from node `source` over the CSR graph (`indices`, `indptr`: int32)\n"
"with the weight costs[order[k]] at CSR position k (`costs` float64, `order`\n"
"int64), +inf on the rows of the states 6*y..6*y+5 of every cell y in\n"
"`excluded` (a tuple of ints in 0..n_cells-1). Stops once every node of the\n"
"tuple `targets` is settled (settles all nodes when `targets` is None). Fills\n"
"`dist` (float64) and `pred` (int32, -9999 where none): final for every\n"
"settled node, +inf and -9999 for nodes never reached, a provisional value for\n"
"nodes reached but not settled. Returns the number of nodes settled.");

static PyObject *search(PyObject *self, PyObject *args)
{
    PyObject *o_costs, *o_order, *o_indices, *o_indptr, *o_excl, *o_targets, *o_dist, *o_pred;
    Py_ssize_t n_cells, source;
    Py_buffer b_costs, b_order, b_indices, b_indptr, b_dist, b_pred;
    PyObject *result = NULL;
    qentry *queue = NULL;
    unsigned char *blocked = NULL;
    unsigned char *wanted = NULL;
    (void)self;

    if (!PyArg_ParseTuple(args, "OOOOnOnOOO:search", &o_costs, &o_order, &o_indices, &o_indptr,
                          &n_cells, &o_excl, &source, &o_targets, &o_dist, &o_pred))
        return NULL;
    if (!PyTuple_Check(o_excl)) {
        PyErr_SetString(PyExc_TypeError, "excluded must be a tuple of cell indices");
        return NULL;
    }
    if (o_targets != Py_None && !PyTuple_Check(o_targets)) {
        PyErr_SetString(PyExc_TypeError, "targets must be a tuple of node indices or None");
        return NULL;
    }
    if (get_buffer(o_costs, &b_costs, 0, "costs", 8, "d") < 0)
        return NULL;
    if (get_buffer(o_order, &b_order, 0, "order", 8, "lq") < 0)
        goto rel_costs;
    if (get_buffer(o_indices, &b_indices, 0, "indices", 4, "i") < 0)
        goto rel_order;
    if (get_buffer(o_indptr, &b_indptr, 0, "indptr", 4, "i") < 0)
        goto rel_indices;
    if (get_buffer(o_dist, &b_dist, 1, "dist", 8, "d") < 0)
        goto rel_indptr;
    if (get_buffer(o_pred, &b_pred, 1, "pred", 4, "i") < 0)
        goto rel_dist;
    {
        const double *costs = b_costs.buf;
        const long long *order = b_order.buf;
        const int *indices = b_indices.buf;
        const int *indptr = b_indptr.buf;
        double *dist = b_dist.buf;
        int *pred = b_pred.buf;
        Py_ssize_t n_costs = b_costs.len / 8, nnz = b_order.len / 8;
        Py_ssize_t n = b_indptr.len / 4 - 1, n_states = 6 * n_cells, k, m, left = 0;
        Py_ssize_t settled = 0, qsize = 0;

        if (n < 1 || b_dist.len / 8 != n || b_pred.len / 4 != n || b_indices.len / 4 != nnz
            || n_cells < 0 || n_states > n || indptr[0] != 0 || indptr[n] != nnz) {
            PyErr_SetString(PyExc_ValueError, "search: array sizes do not match");
            goto done;
        }
        for (k = 0; k < n; k++)
            if (indptr[k] > indptr[k + 1]) {
                PyErr_SetString(PyExc_ValueError, "search: indptr must not decrease");
                goto done;
            }
        for (k = 0; k < nnz; k++)
            if (indices[k] < 0 || indices[k] >= n || order[k] < 0 || order[k] >= n_costs) {
                PyErr_SetString(PyExc_ValueError, "search: indices or order out of range");
                goto done;
            }
        if (source < 0 || source >= n) {
            PyErr_SetString(PyExc_ValueError, "search: source out of range");
            goto done;
        }
        queue = malloc((size_t)(nnz + 1) * sizeof(qentry)); /* one push per improvement */
        blocked = calloc((size_t)(n_cells > 0 ? n_cells : 1), 1);
        wanted = calloc((size_t)n, 1);
        if (!queue || !blocked || !wanted) {
            PyErr_NoMemory();
            goto done;
        }
        for (m = 0; m < PyTuple_GET_SIZE(o_excl); m++) {
            Py_ssize_t y = PyLong_AsSsize_t(PyTuple_GET_ITEM(o_excl, m));
            if (y == -1 && PyErr_Occurred())
                goto done;
            if (y < 0 || y >= n_cells) {
                PyErr_SetString(PyExc_ValueError, "search: excluded cell out of range");
                goto done;
            }
            blocked[y] = 1;
        }
        if (o_targets == Py_None) {
            left = -1; /* never counts down to 0: settle everything */
        } else {
            for (m = 0; m < PyTuple_GET_SIZE(o_targets); m++) {
                Py_ssize_t t = PyLong_AsSsize_t(PyTuple_GET_ITEM(o_targets, m));
                if (t == -1 && PyErr_Occurred())
                    goto done;
                if (t < 0 || t >= n) {
                    PyErr_SetString(PyExc_ValueError, "search: target out of range");
                    goto done;
                }
                if (!wanted[t]) {
                    wanted[t] = 1;
                    left++;
                }
            }
        }
        for (k = 0; k < n; k++) {
            dist[k] = INFINITY;
            pred[k] = NO_PRED;
        }
        dist[source] = 0.0;
        if (left != 0)
            q_push(queue, &qsize, 0.0, (int)source);
        while (qsize > 0) {
            qentry top = q_pop(queue, &qsize);
            int v = top.v;
            int cut = v < n_states && blocked[v / 6];
            if (dist[v] < top.d)
                continue; /* stale entry: v was settled at a smaller distance */
            settled++;
            if (wanted[v] && --left == 0)
                break;
            for (k = indptr[v]; k < indptr[v + 1]; k++) {
                int u = indices[k];
                double next = top.d + (cut ? INFINITY : costs[order[k]]);
                if (dist[u] > next) { /* scipy also tests next <= limit: limit is +inf */
                    dist[u] = next;
                    pred[u] = v;
                    q_push(queue, &qsize, next, u);
                }
            }
        }
        result = PyLong_FromSsize_t(settled);
    }
done:
    free(queue);
    free(blocked);
    free(wanted);
    PyBuffer_Release(&b_pred);
rel_dist:
    PyBuffer_Release(&b_dist);
rel_indptr:
    PyBuffer_Release(&b_indptr);
rel_indices:
    PyBuffer_Release(&b_indices);
rel_order:
    PyBuffer_Release(&b_order);
rel_costs:
    PyBuffer_Release(&b_costs);
    return result;
}

static PyMethodDef methods[] = {
    {"search", search, METH_VARARGS, search_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_dijkstra",
    "Compiled Dijkstra search of the router (scipy's settle order, early stop).", -1, methods,
};

PyMODINIT_FUNC PyInit__dijkstra(void)
{
    return PyModule_Create(&module);
}
