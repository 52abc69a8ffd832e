/*
 * hexbridge.model._speedups: the model core's two hot kernels, compiled. Plain numeric
 * code like the rest of the model core: nothing here knows of SUMO.
 *
 * StateGraph: the router's state graph (a CSR graph, built once per grid by
 * hexbridge.model.router.Router) with Dijkstra on it.
 *   search()  Dijkstra from one node, stopping once the requested nodes are settled;
 *   plan()    Router.plan's query: the search from the destination's goal node,
 *             the choice of the first arc and the walk along the predecessors.
 * cell_costs_counts(): the (n, 6, 6) cost array max(U + 1 - k T / max(sum(T), 1), floor);
 * hold_costs_counts(): the six first-arc costs after a hold timeout.
 *
 * Same results as the numpy/scipy code they replace, to the bit (the tests in
 * tests/test_router_compiled.py compare them, and tests/test_speedups.py whole runs):
 *
 * - Which of two equal-cost paths comes out depends on the order in which nodes of
 *   equal distance are settled. The search settles in increasing distance and, at
 *   equal distance, in decreasing node index; a node's predecessor is the first
 *   settled node that gave it its final distance (relaxation on strict improvement
 *   only). That is scipy.sparse.csgraph.dijkstra's order since scipy 1.16 (a
 *   std::priority_queue of (-distance, node) pairs; older releases used a
 *   Fibonacci heap with another tie order), so the compiled router and the scipy
 *   one return the same paths and the same floating-point costs.
 * - Stopping early changes nothing for the nodes that are read: a settled node's
 *   distance and predecessor are final, its predecessor was settled before it, and
 *   every step up to that moment is the step the full search makes.
 * - Floating point: the same operations in the same order as the Python code
 *   (setup.py compiles with -ffp-contract=off: no fused multiply-add). The cost
 *   kernel sums each cell's 36 counts in its own order, which gives numpy's sum
 *   only because counts are whole numbers (exact in any order); it refuses any
 *   other view (returns False) and the caller uses numpy.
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
#define N_EDGES 6

/* ------------------------------------------------------------------------- */
/* the queue: entries (distance, node), popped in increasing distance and equal
 * distances in decreasing node index. Entries are pushed only on a strict
 * improvement, so no two are equal and the pop order is total. */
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
    qentry e = {d, v};
    Py_ssize_t k = (*size)++;
    while (k > 0) {
        Py_ssize_t parent = (k - 1) / 2;
        if (!before(&e, &q[parent]))
            break;
        q[k] = q[parent];
        k = parent;
    }
    q[k] = e;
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

/* ------------------------------------------------------------------------- */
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

/* a C copy of a 1-d array of ints (int32 or int64 items); NULL on error */
static long long *copy_ints(PyObject *obj, const char *name, Py_ssize_t *len)
{
    Py_buffer b;
    long long *out;
    Py_ssize_t k;
    if (PyObject_GetBuffer(obj, &b, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0)
        return NULL;
    if (!b.format || b.format[1] != '\0'
        || !((b.itemsize == 4 && b.format[0] == 'i')
             || (b.itemsize == 8 && strchr("lq", b.format[0])))) {
        PyErr_Format(PyExc_ValueError, "%s must be a contiguous int32 or int64 array", name);
        PyBuffer_Release(&b);
        return NULL;
    }
    *len = b.len / b.itemsize;
    out = malloc((size_t)(*len > 0 ? *len : 1) * sizeof(long long));
    if (!out) {
        PyBuffer_Release(&b);
        PyErr_NoMemory();
        return NULL;
    }
    for (k = 0; k < *len; k++)
        out[k] = b.itemsize == 4 ? ((const int *)b.buf)[k] : ((const long long *)b.buf)[k];
    PyBuffer_Release(&b);
    return out;
}

/* ------------------------------------------------------------------------- */
typedef struct {
    PyObject_HEAD
    Py_ssize_t n, nnz, n_costs, n_cells, n_states;
    int *indptr, *indices, *nb, *target;
    long long *order;
    double *dist;
    int *pred;
    qentry *queue;
    unsigned char *wanted, *blocked;
} StateGraph;

static void graph_free_arrays(StateGraph *g)
{
    free(g->indptr);
    free(g->indices);
    free(g->nb);
    free(g->target);
    free(g->order);
    free(g->dist);
    free(g->pred);
    free(g->queue);
    free(g->wanted);
    free(g->blocked);
    g->indptr = g->indices = g->nb = g->target = g->pred = NULL;
    g->order = NULL;
    g->dist = NULL;
    g->queue = NULL;
    g->wanted = g->blocked = NULL;
}

static void graph_dealloc(StateGraph *g)
{
    graph_free_arrays(g);
    Py_TYPE(g)->tp_free((PyObject *)g);
}

static int fail(const char *msg)
{
    PyErr_SetString(PyExc_ValueError, msg);
    return -1;
}

static int graph_init(StateGraph *g, PyObject *args, PyObject *kwds)
{
    static char *kwlist[] = {"indptr", "indices", "order", "n_costs", "neighbours", "targets",
                             NULL};
    PyObject *o_indptr, *o_indices, *o_order, *o_nb, *o_target;
    Py_ssize_t n_costs, len_indptr, len_indices, len_order, len_nb, len_target, k;
    long long *indptr = NULL, *indices = NULL, *nb = NULL, *target = NULL;
    int rc = -1;

    if (!PyArg_ParseTupleAndKeywords(args, kwds, "OOOnOO:StateGraph", kwlist, &o_indptr,
                                     &o_indices, &o_order, &n_costs, &o_nb, &o_target))
        return -1;
    graph_free_arrays(g);
    if (!(indptr = copy_ints(o_indptr, "indptr", &len_indptr))
        || !(indices = copy_ints(o_indices, "indices", &len_indices))
        || !(g->order = copy_ints(o_order, "order", &len_order))
        || !(nb = copy_ints(o_nb, "neighbours", &len_nb))
        || !(target = copy_ints(o_target, "targets", &len_target)))
        goto out;
    g->n = len_indptr - 1;
    g->nnz = len_indices;
    g->n_costs = n_costs;
    if (g->n < 1 || g->n > 0x7fffffff || len_order != g->nnz || indptr[0] != 0
        || indptr[g->n] != g->nnz) {
        fail("StateGraph: indptr, indices and order do not describe one CSR graph");
        goto out;
    }
    for (k = 0; k < g->n; k++)
        if (indptr[k] > indptr[k + 1]) {
            fail("StateGraph: indptr must not decrease");
            goto out;
        }
    for (k = 0; k < g->nnz; k++)
        if (indices[k] < 0 || indices[k] >= g->n || g->order[k] < 0 || g->order[k] >= n_costs) {
            fail("StateGraph: indices or order out of range");
            goto out;
        }
    if (len_nb != len_target || len_nb % N_EDGES || len_nb > g->n) {
        fail("StateGraph: neighbours and targets must both be (n_cells, 6)");
        goto out;
    }
    g->n_cells = len_nb / N_EDGES;
    g->n_states = len_nb;
    for (k = 0; k < len_nb; k++)
        if (nb[k] < -1 || nb[k] >= g->n_cells || target[k] < 0 || target[k] >= g->n) {
            fail("StateGraph: neighbours or targets out of range");
            goto out;
        }
    g->indptr = malloc((size_t)(g->n + 1) * sizeof(int));
    g->indices = malloc((size_t)(g->nnz > 0 ? g->nnz : 1) * sizeof(int));
    g->nb = malloc((size_t)(len_nb > 0 ? len_nb : 1) * sizeof(int));
    g->target = malloc((size_t)(len_nb > 0 ? len_nb : 1) * sizeof(int));
    g->dist = malloc((size_t)g->n * sizeof(double));
    g->pred = malloc((size_t)g->n * sizeof(int));
    g->queue = malloc((size_t)(g->nnz + 1) * sizeof(qentry)); /* one push per improvement */
    g->wanted = calloc((size_t)g->n, 1);
    g->blocked = calloc((size_t)(g->n_cells > 0 ? g->n_cells : 1), 1);
    if (!g->indptr || !g->indices || !g->nb || !g->target || !g->dist || !g->pred || !g->queue
        || !g->wanted || !g->blocked) {
        PyErr_NoMemory();
        goto out;
    }
    for (k = 0; k <= g->n; k++)
        g->indptr[k] = (int)indptr[k];
    for (k = 0; k < g->nnz; k++)
        g->indices[k] = (int)indices[k];
    for (k = 0; k < len_nb; k++) {
        g->nb[k] = (int)nb[k];
        g->target[k] = (int)target[k];
    }
    rc = 0;
out:
    if (rc < 0)
        graph_free_arrays(g);
    free(indptr);
    free(indices);
    free(nb);
    free(target);
    return rc;
}

/* mark the excluded cells (a tuple of ints) in g->blocked; -1 on error */
static int mark_blocked(StateGraph *g, PyObject *excl, int on)
{
    Py_ssize_t m;
    for (m = 0; m < PyTuple_GET_SIZE(excl); m++) {
        Py_ssize_t y = PyLong_AsSsize_t(PyTuple_GET_ITEM(excl, m));
        if (y == -1 && PyErr_Occurred())
            return -1;
        if (y < 0 || y >= g->n_cells) {
            PyErr_SetString(PyExc_ValueError, "excluded cell out of range");
            return -1;
        }
        g->blocked[y] = (unsigned char)on;
    }
    return 0;
}

/* Dijkstra from `source`; stops when `left` wanted nodes are settled (never when
 * left < 0). g->wanted and g->blocked are set by the caller. */
static Py_ssize_t run_search(StateGraph *g, const double *costs, Py_ssize_t source,
                             Py_ssize_t left)
{
    const int *indptr = g->indptr, *indices = g->indices;
    const long long *order = g->order;
    double *dist = g->dist;
    int *pred = g->pred;
    qentry *queue = g->queue;
    Py_ssize_t k, settled = 0, qsize = 0;

    for (k = 0; k < g->n; k++) {
        dist[k] = INFINITY;
        pred[k] = NO_PRED;
    }
    dist[source] = 0.0;
    if (left != 0)
        q_push(queue, &qsize, 0.0, (int)source);
    while (qsize > 0) {
        qentry top = q_pop(queue, &qsize);
        int v = top.v;
        int cut = v < g->n_states && g->blocked[v / N_EDGES];
        if (dist[v] < top.d)
            continue; /* stale entry: v was settled at a smaller distance */
        settled++;
        if (g->wanted[v] && --left == 0)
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
    return settled;
}

/* 1 if every value is >= 0 (+inf allowed; NaN and negatives are not) */
static int all_nonnegative(const double *x, Py_ssize_t n)
{
    Py_ssize_t k;
    for (k = 0; k < n; k++)
        if (!(x[k] >= 0.0))
            return 0;
    return 1;
}

/* The cost array of a query. Dijkstra needs arcs >= 0: with a negative or NaN
 * weight a node could be settled again and the queue outgrow its nnz + 1 slots. */
static int get_costs(StateGraph *g, PyObject *o_costs, Py_buffer *b)
{
    if (get_buffer(o_costs, b, 0, "costs", 8, "d") < 0)
        return -1;
    if (b->len / 8 != g->n_costs) {
        PyErr_Format(PyExc_ValueError, "costs must hold %zd values, got %zd", g->n_costs,
                     b->len / 8);
        PyBuffer_Release(b);
        return -1;
    }
    if (!all_nonnegative(b->buf, g->n_costs)) {
        PyErr_SetString(PyExc_ValueError, "costs must be >= 0 (+inf allowed), no NaN");
        PyBuffer_Release(b);
        return -1;
    }
    return 0;
}

PyDoc_STRVAR(search_doc,
"search(costs, excluded, source, targets, dist, pred) -> int\n"
"\n"
"Dijkstra from node `source`, the arc at CSR position k weighing costs[order[k]]\n"
"(+inf into the six states of every cell of the tuple `excluded`). Stops once\n"
"every node of the tuple `targets` is settled (settles all when `targets` is\n"
"None). Writes `dist` (float64) and `pred` (int32, -9999 where none): final for\n"
"every settled node, +inf and -9999 for nodes never reached, a provisional\n"
"value for nodes reached but not settled. Returns the number of nodes settled.");

static PyObject *graph_search(StateGraph *g, PyObject *args)
{
    PyObject *o_costs, *o_excl, *o_targets, *o_dist, *o_pred, *result = NULL;
    Py_ssize_t source, left = 0, m;
    Py_buffer b_costs, b_dist, b_pred;

    if (!g->indptr) {
        PyErr_SetString(PyExc_ValueError, "StateGraph not initialised");
        return NULL;
    }
    if (!PyArg_ParseTuple(args, "OO!nOOO:search", &o_costs, &PyTuple_Type, &o_excl, &source,
                          &o_targets, &o_dist, &o_pred))
        return NULL;
    if (o_targets != Py_None && !PyTuple_Check(o_targets)) {
        PyErr_SetString(PyExc_TypeError, "targets must be a tuple of node indices or None");
        return NULL;
    }
    if (source < 0 || source >= g->n) {
        PyErr_SetString(PyExc_ValueError, "source out of range");
        return NULL;
    }
    if (get_costs(g, o_costs, &b_costs) < 0)
        return NULL;
    if (get_buffer(o_dist, &b_dist, 1, "dist", 8, "d") < 0)
        goto rel_costs;
    if (get_buffer(o_pred, &b_pred, 1, "pred", 4, "i") < 0)
        goto rel_dist;
    if (b_dist.len / 8 != g->n || b_pred.len / 4 != g->n) {
        PyErr_SetString(PyExc_ValueError, "dist and pred must have one item per node");
        goto rel_pred;
    }
    memset(g->wanted, 0, (size_t)g->n);
    if (o_targets == Py_None) {
        left = -1;
    } else {
        for (m = 0; m < PyTuple_GET_SIZE(o_targets); m++) {
            Py_ssize_t t = PyLong_AsSsize_t(PyTuple_GET_ITEM(o_targets, m));
            if (t == -1 && PyErr_Occurred())
                goto rel_pred;
            if (t < 0 || t >= g->n) {
                PyErr_SetString(PyExc_ValueError, "target out of range");
                goto rel_pred;
            }
            if (!g->wanted[t]) {
                g->wanted[t] = 1;
                left++;
            }
        }
    }
    if (mark_blocked(g, o_excl, 1) == 0) {
        Py_ssize_t settled = run_search(g, b_costs.buf, source, left);
        memcpy(b_dist.buf, g->dist, (size_t)g->n * sizeof(double));
        memcpy(b_pred.buf, g->pred, (size_t)g->n * sizeof(int));
        result = PyLong_FromSsize_t(settled);
    }
    memset(g->blocked, 0, (size_t)(g->n_cells > 0 ? g->n_cells : 1));
rel_pred: /* plan() relies on the scratch flags being clear between calls */
    memset(g->wanted, 0, (size_t)g->n);
    PyBuffer_Release(&b_pred);
rel_dist:
    PyBuffer_Release(&b_dist);
rel_costs:
    PyBuffer_Release(&b_costs);
    return result;
}

PyDoc_STRVAR(plan_doc,
"plan(costs, first, cell, entry, goal, dest_cell, dest_edge, excluded, tie_rtol, tie_u)\n"
"\n"
"Router.plan on the state graph: Dijkstra from node `goal` (the destination's\n"
"goal node) until the states the current cell's exits lead to are settled; the\n"
"first arc from (cell, entry), costs[cell, entry] or `first` (6 float64, or\n"
"None): the exits whose total is within tie_rtol of the least are tied; tie_u < 0\n"
"takes the lowest of them, tie_u in [0, 1) the one at floor(tie_u * n_tied); then\n"
"the predecessors to the goal. Returns None when the goal cannot be reached, else\n"
"(exit_edge, cost, crossings, tied) with crossings a tuple of (cell, entry, exit)\n"
"and tied the tied exits in increasing order.");

static PyObject *graph_plan(StateGraph *g, PyObject *args)
{
    PyObject *o_costs, *o_first, *o_excl, *result = NULL, *crossings = NULL, *tied = NULL;
    Py_ssize_t cell, entry, goal, dest_cell, dest_edge, left = 0, j, j0, node, count, n_tied;
    Py_ssize_t tied_j[N_EDGES];
    double tie_rtol, tie_u, fac[N_EDGES], totals[N_EDGES], best, thr;
    int usable[N_EDGES];
    const double *costs;
    Py_buffer b_costs, b_first;

    if (!g->indptr || g->n_cells < 1 || g->n_costs != g->n_cells * 36) {
        PyErr_SetString(PyExc_ValueError, "plan needs the StateGraph of a grid: (n, 6, 6) costs");
        return NULL;
    }
    if (!PyArg_ParseTuple(args, "OOnnnnnO!dd:plan", &o_costs, &o_first, &cell, &entry, &goal,
                          &dest_cell, &dest_edge, &PyTuple_Type, &o_excl, &tie_rtol, &tie_u))
        return NULL;
    if (!(tie_rtol >= 0.0 && tie_rtol < INFINITY)) {
        PyErr_SetString(PyExc_ValueError, "plan: tie_rtol must be a finite number >= 0");
        return NULL;
    }
    if (!(tie_u < 1.0)) { /* NaN too */
        PyErr_SetString(PyExc_ValueError, "plan: tie_u must be < 0 (lowest) or in [0, 1)");
        return NULL;
    }
    if (cell < 0 || cell >= g->n_cells || entry < 0 || entry >= N_EDGES || goal < g->n_states
        || goal >= g->n || dest_cell < 0 || dest_cell >= g->n_cells || dest_edge < 0
        || dest_edge >= N_EDGES) {
        PyErr_SetString(PyExc_ValueError, "plan: cell, entry, goal or destination out of range");
        return NULL;
    }
    if (get_costs(g, o_costs, &b_costs) < 0)
        return NULL;
    costs = b_costs.buf;
    if (o_first == Py_None) {
        for (j = 0; j < N_EDGES; j++)
            fac[j] = costs[(cell * N_EDGES + entry) * N_EDGES + j];
    } else {
        if (get_buffer(o_first, &b_first, 0, "first", 8, "d") < 0)
            goto rel_costs;
        if (b_first.len / 8 != N_EDGES) {
            PyErr_SetString(PyExc_ValueError, "first must hold 6 values");
            PyBuffer_Release(&b_first);
            goto rel_costs;
        }
        memcpy(fac, b_first.buf, sizeof fac);
        PyBuffer_Release(&b_first);
        if (!all_nonnegative(fac, N_EDGES)) {
            PyErr_SetString(PyExc_ValueError, "first must be >= 0 (+inf allowed), no NaN");
            goto rel_costs;
        }
    }
    if (mark_blocked(g, o_excl, 1) < 0)
        goto unblock;
    for (j = 0; j < N_EDGES; j++) {
        int y = g->nb[cell * N_EDGES + j];
        usable[j] = (cell == dest_cell && j == dest_edge) || (y >= 0 && !g->blocked[y]);
        if (usable[j] && !(cell == dest_cell && j == dest_edge)) {
            int t = g->target[cell * N_EDGES + j];
            if (!g->wanted[t]) {
                g->wanted[t] = 1;
                left++;
            }
        }
    }
    run_search(g, costs, goal, left);
    for (j = 0; j < N_EDGES; j++) {
        totals[j] = INFINITY;
        if (!usable[j])
            continue;
        if (cell == dest_cell && j == dest_edge)
            totals[j] = fac[j];
        else
            totals[j] = fac[j] + g->dist[g->target[cell * N_EDGES + j]];
    }
    best = totals[0];
    for (j = 1; j < N_EDGES; j++)
        if (totals[j] < best)
            best = totals[j];
    if (!(best < INFINITY)) {
        result = Py_None;
        Py_INCREF(result);
        goto unblock;
    }
    thr = best + tie_rtol * best; /* >= best: every value here is >= 0 */
    n_tied = 0;
    for (j = 0; j < N_EDGES; j++)
        if (totals[j] <= thr)
            tied_j[n_tied++] = j;
    if (tie_u < 0.0) {
        j0 = tied_j[0];
    } else {
        Py_ssize_t m = (Py_ssize_t)(tie_u * (double)n_tied);
        j0 = tied_j[m < n_tied ? m : n_tied - 1];
    }
    tied = PyTuple_New(n_tied);
    if (!tied)
        goto unblock;
    for (j = 0; j < n_tied; j++) {
        PyObject *item = PyLong_FromSsize_t(tied_j[j]);
        if (!item)
            goto unblock;
        PyTuple_SET_ITEM(tied, j, item);
    }
    /* count the crossings, then build the tuple */
    node = (cell == dest_cell && j0 == dest_edge) ? goal : g->target[cell * N_EDGES + j0];
    for (count = 1; node != goal; count++) {
        Py_ssize_t nxt = g->pred[node];
        if (!(nxt == goal || (0 <= nxt && nxt < g->n_states)) || count > g->n) {
            PyErr_SetString(PyExc_RuntimeError, "broken predecessor chain");
            goto unblock;
        }
        node = nxt;
    }
    crossings = PyTuple_New(count);
    if (!crossings)
        goto unblock;
    node = (cell == dest_cell && j0 == dest_edge) ? goal : g->target[cell * N_EDGES + j0];
    {
        Py_ssize_t x = cell, e = entry, xj = j0, m;
        for (m = 0; m < count; m++) {
            PyObject *item = Py_BuildValue("(nnn)", x, e, xj);
            if (!item)
                goto unblock;
            PyTuple_SET_ITEM(crossings, m, item);
            if (node == goal)
                break;
            x = node / N_EDGES;
            e = node % N_EDGES;
            {
                Py_ssize_t nxt = g->pred[node];
                xj = nxt == goal ? dest_edge : (nxt % N_EDGES + 3) % N_EDGES;
                node = nxt;
            }
        }
    }
    result = Py_BuildValue("(ndOO)", j0, totals[j0], crossings, tied);
unblock: /* the scratch flags are all clear between calls */
    for (j = 0; j < N_EDGES; j++)
        g->wanted[g->target[cell * N_EDGES + j]] = 0;
    memset(g->blocked, 0, (size_t)g->n_cells);
    Py_XDECREF(crossings);
    Py_XDECREF(tied);
rel_costs:
    PyBuffer_Release(&b_costs);
    return result;
}

static PyObject *graph_get_n(StateGraph *g, void *closure)
{
    (void)closure;
    return PyLong_FromSsize_t(g->n);
}

static PyMethodDef graph_methods[] = {
    {"search", (PyCFunction)graph_search, METH_VARARGS, search_doc},
    {"plan", (PyCFunction)graph_plan, METH_VARARGS, plan_doc},
    {NULL, NULL, 0, NULL},
};

static PyGetSetDef graph_getset[] = {
    {"n_nodes", (getter)graph_get_n, NULL, "number of nodes", NULL},
    {NULL, NULL, NULL, NULL, NULL},
};

PyDoc_STRVAR(graph_doc,
"StateGraph(indptr, indices, order, n_costs, neighbours, targets)\n"
"\n"
"A CSR graph (indptr, indices: int arrays) whose arc at CSR position k weighs\n"
"costs[order[k]] for a cost array of n_costs float64 given to each query.\n"
"neighbours and targets ((n_cells, 6) ints, flattened; empty for a plain graph)\n"
"are the grid's neighbour cells (-1 outside) and the node each exit leads to;\n"
"the first 6 * n_cells nodes are the states (cell, entry). Checked once here.");

static PyTypeObject StateGraphType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "hexbridge.model._speedups.StateGraph",
    .tp_basicsize = sizeof(StateGraph),
    .tp_dealloc = (destructor)graph_dealloc,
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = graph_doc,
    .tp_methods = graph_methods,
    .tp_getset = graph_getset,
    .tp_init = (initproc)graph_init,
    .tp_new = PyType_GenericNew,
};

/* ------------------------------------------------------------------------- */
/* the sum of one cell's 36 counts; -1 if they are not all whole numbers below 2**53 */
static double counts_total(const double *tc)
{
    double total = 0.0;
    int m;
    for (m = 0; m < 36; m++) {
        if (tc[m] == 0.0)  /* most pairs of a map: a whole number, and adds nothing */
            continue;
        if (!(tc[m] >= 0.0 && tc[m] < 9007199254740992.0 && floor(tc[m]) == tc[m]))
            return -1.0;
        total += tc[m];
    }
    return total < 9007199254740992.0 ? total : -1.0;
}

/* max(u + (1 - (k * t) / safe), floor) as numpy computes it (np.maximum: NaN stays) */
static double arc_cost(double u, double t, double k, double safe, double floor_cost)
{
    double c = u + (1.0 - (k * t) / safe);
    return (c >= floor_cost || c != c) ? c : floor_cost;
}

/* the cost kernels' float64 buffers: U and T read, out written; sizes checked by
 * the caller. Released with release_buffers(b, 3). */
static int get_cost_buffers(PyObject *o_u, PyObject *o_t, PyObject *o_out, Py_buffer b[3],
                            const char *u_name, const char *t_name)
{
    if (get_buffer(o_u, &b[0], 0, u_name, 8, "d") < 0)
        return -1;
    if (get_buffer(o_t, &b[1], 0, t_name, 8, "d") < 0) {
        PyBuffer_Release(&b[0]);
        return -1;
    }
    if (get_buffer(o_out, &b[2], 1, "out", 8, "d") < 0) {
        PyBuffer_Release(&b[1]);
        PyBuffer_Release(&b[0]);
        return -1;
    }
    return 0;
}

static void release_buffers(Py_buffer *b, int n)
{
    while (n-- > 0)
        PyBuffer_Release(&b[n]);
}

PyDoc_STRVAR(cell_costs_doc,
"cell_costs_counts(U, T, k, floor, out) -> bool\n"
"\n"
"out = max(U + (1 - (k * T) / s), floor) per cell, s = max(sum(T) of the cell, 1)\n"
"(docs/model.md, section 3; for counts the sum, or 1 when it is 0) (float64 arrays of n * 36 values; the operations of\n"
"hexbridge.model.costs.cell_costs in its order). Only for whole-number counts below\n"
"2**53, whose sum is exact in any order: returns False, with `out` undefined,\n"
"if T holds anything else.");

static PyObject *cell_costs_counts(PyObject *self, PyObject *args)
{
    PyObject *o_u, *o_t, *o_out, *result = NULL;
    double k, floor_cost;
    Py_buffer b[3];
    (void)self;

    if (!PyArg_ParseTuple(args, "OOddO:cell_costs_counts", &o_u, &o_t, &k, &floor_cost, &o_out))
        return NULL;
    if (get_cost_buffers(o_u, o_t, o_out, b, "U", "T") < 0)
        return NULL;
    if (b[0].len != b[1].len || b[0].len != b[2].len || (b[0].len / 8) % 36) {
        PyErr_SetString(PyExc_ValueError, "U, T and out must all hold n * 36 values");
    } else {
        const double *u = b[0].buf, *t = b[1].buf;
        double *out = b[2].buf;
        Py_ssize_t n = b[0].len / 8 / 36, x;
        int whole = 1, m;
        /* a pair never flown (T = 0) costs u + 1 whatever the total: (k * 0) / s is
         * +-0 for a finite k, and 1 - (+-0) is 1 (the same float, no division) */
        const int k_finite = isfinite(k);
        for (x = 0; x < n && whole; x++) {
            const double *tc = t + 36 * x, *uc = u + 36 * x;
            double *oc = out + 36 * x;
            double total = counts_total(tc), safe = total >= 1.0 ? total : 1.0;
            whole = total >= 0.0;
            for (m = 0; m < 36 && whole; m++) {
                if (tc[m] == 0.0 && k_finite) {
                    double c = uc[m] + 1.0;
                    oc[m] = (c >= floor_cost || c != c) ? c : floor_cost;
                } else {
                    oc[m] = arc_cost(uc[m], tc[m], k, safe, floor_cost);
                }
            }
        }
        result = PyBool_FromLong(whole);
    }
    release_buffers(b, 3);
    return result;
}

PyDoc_STRVAR(hold_costs_doc,
"hold_costs_counts(U_row, T_cell, entry, held, k, floor, out) -> bool\n"
"\n"
"The first arc after a hold timeout: out[j] = max(U_row[j] + (1 - (k * T_cell[entry,\n"
"j]) / s), floor), s = max(sum(T_cell), 1), and out[held] = +inf\n"
"(hexbridge.model.costs.hold_first_arc_costs, same operations). U_row and out hold 6\n"
"float64, T_cell 36. Returns False, `out` undefined, unless T_cell holds\n"
"whole-number counts below 2**53.");

static PyObject *hold_costs_counts(PyObject *self, PyObject *args)
{
    PyObject *o_u, *o_t, *o_out, *result = NULL;
    Py_ssize_t entry, held;
    double k, floor_cost;
    Py_buffer b[3];
    (void)self;

    if (!PyArg_ParseTuple(args, "OOnnddO:hold_costs_counts", &o_u, &o_t, &entry, &held, &k,
                          &floor_cost, &o_out))
        return NULL;
    if (entry < 0 || entry >= N_EDGES || held < 0 || held >= N_EDGES) {
        PyErr_SetString(PyExc_ValueError, "entry and held must be edges 0..5");
        return NULL;
    }
    if (get_cost_buffers(o_u, o_t, o_out, b, "U_row", "T_cell") < 0)
        return NULL;
    if (b[0].len != 8 * N_EDGES || b[1].len != 8 * 36 || b[2].len != 8 * N_EDGES) {
        PyErr_SetString(PyExc_ValueError, "U_row and out must hold 6 values, T_cell 36");
    } else {
        const double *u = b[0].buf, *tc = b[1].buf;
        double *out = b[2].buf, total = counts_total(tc), safe = total >= 1.0 ? total : 1.0;
        int j;
        if (total >= 0.0) {
            for (j = 0; j < N_EDGES; j++)
                out[j] = arc_cost(u[j], tc[entry * N_EDGES + j], k, safe, floor_cost);
            out[held] = INFINITY;
        }
        result = PyBool_FromLong(total >= 0.0);
    }
    release_buffers(b, 3);
    return result;
}

static PyMethodDef module_methods[] = {
    {"cell_costs_counts", cell_costs_counts, METH_VARARGS, cell_costs_doc},
    {"hold_costs_counts", hold_costs_counts, METH_VARARGS, hold_costs_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_speedups",
    "The model core's hot kernels in C: the router's Dijkstra, the cost array.", -1,
    module_methods,
};

PyMODINIT_FUNC PyInit__speedups(void)
{
    PyObject *m;
    if (PyType_Ready(&StateGraphType) < 0)
        return NULL;
    m = PyModule_Create(&module);
    if (!m)
        return NULL;
    Py_INCREF(&StateGraphType);
    if (PyModule_AddObject(m, "StateGraph", (PyObject *)&StateGraphType) < 0) {
        Py_DECREF(&StateGraphType);
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
