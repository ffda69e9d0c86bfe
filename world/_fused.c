/* world._fused: compiled kernels for the reward shapes of world/reward.py, fused with the prediction.
 *
 * A schema values an action by r(m_hat) with m_hat = L m + o.  Two kernels: "band"
 * (world.reward.wall_band: the contact and proximity wall shapes) and "exp" (prey_proximity,
 * predator_proximity).  They compute the Python definitions' expressions in the same order,
 * with every operation rounded to double as Python rounds it, so the results are bitwise those
 * of the Python definitions (tests/test_world_reward.py checks every shape listed in
 * world.reward._KERNELS on the same inputs).  A shape without a kernel runs in Python.  What
 * keeps the bits equal:
 *
 *   - each expression is written in Python's evaluation order (left to right, one rounding per
 *     operation), and the module is compiled with -ffp-contract=off, so no a*b+c becomes a
 *     fused multiply-add (pyproject.toml);
 *   - exp is the C library's, which is what math.exp calls;
 *   - hypot is math.hypot itself, called through the C API: CPython computes it with its own
 *     algorithm, not the C library's hypot, and that algorithm differs between versions;
 *
 * The module holds no Python objects per function, only doubles, so a call does no attribute
 * or constant loads: unpack the percept, compute, box the result.
 */

#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stddef.h>

static PyObject *math_hypot = NULL; /* math.hypot, looked up once at import */

typedef struct {
    PyObject_HEAD
    vectorcallfunc vectorcall;
    PyObject *label; /* for repr: "centre obstacles", "gains prey", ... */
    int creature;    /* 0: the obstacle reward; 1: the prey or predator reward */
    double L[4][4];  /* the percept's coefficients, row i predicts component i */
    double o[4];     /* the offset */
    double C[4][2];  /* the action's coefficients (the local pass only) */
    double scale;    /* band: the reach [m]; exp: the decay length [m] */
    double weight;   /* band: the weight; exp: the signed weight */
} FusedReward;

static int
as_double(PyObject *x, double *out)
{
    if (PyFloat_CheckExact(x)) {
        *out = PyFloat_AS_DOUBLE(x);
        return 0;
    }
    *out = PyFloat_AsDouble(x);
    return (*out == -1.0 && PyErr_Occurred()) ? -1 : 0;
}

/* The percept m: 4 numbers, as `m1, m2, m3, m4 = m` takes them. */
static int
unpack_percept(PyObject *m, double v[4])
{
    if (PyTuple_CheckExact(m) && PyTuple_GET_SIZE(m) == 4) {
        for (int i = 0; i < 4; i++) {
            if (as_double(PyTuple_GET_ITEM(m, i), &v[i]) < 0)
                return -1;
        }
        return 0;
    }
    PyObject *seq = PySequence_Fast(m, "a percept is a sequence of 4 numbers");
    if (seq == NULL)
        return -1;
    Py_ssize_t n = PySequence_Fast_GET_SIZE(seq);
    if (n != 4) {
        PyErr_Format(PyExc_ValueError, "a percept has 4 components, got %zd", n);
        Py_DECREF(seq);
        return -1;
    }
    for (int i = 0; i < 4; i++) {
        if (as_double(PySequence_Fast_GET_ITEM(seq, i), &v[i]) < 0) {
            Py_DECREF(seq);
            return -1;
        }
    }
    Py_DECREF(seq);
    return 0;
}

/* Row i of L m + o, in the Python source's order: a0*m1 + a1*m2 + a2*m3 + a3*m4 + o. */
static inline double
row(const FusedReward *f, int i, const double m[4])
{
    return f->L[i][0] * m[0] + f->L[i][1] * m[1] + f->L[i][2] * m[2] + f->L[i][3] * m[3] + f->o[i];
}

/* wall_band(d, reach, weight) of the predicted distances d. */
static inline double
obstacle_value(const FusedReward *f, const double d[4])
{
    double penalty = 0.0;
    for (int i = 0; i < 4; i++) {
        double closeness = 1.0 - d[i] / f->scale;
        if (closeness > 0.0)
            penalty += closeness * closeness;
    }
    return -f->weight * penalty;
}

/* weight * exp(-hypot(x, y) / length) of the predicted position (x, y): prey_proximity, predator_proximity. */
static int
creature_value(const FusedReward *f, double x, double y, double *out)
{
    PyObject *args[2] = {PyFloat_FromDouble(x), PyFloat_FromDouble(y)};
    if (args[0] == NULL || args[1] == NULL) {
        Py_XDECREF(args[0]);
        Py_XDECREF(args[1]);
        return -1;
    }
    PyObject *norm = PyObject_Vectorcall(math_hypot, args, 2, NULL);
    Py_DECREF(args[0]);
    Py_DECREF(args[1]);
    if (norm == NULL)
        return -1;
    double h = PyFloat_AsDouble(norm);
    Py_DECREF(norm);
    *out = f->weight * exp(-h / f->scale);
    return 0;
}

/* f(m) = r(L m + o) */
static PyObject *
centre_call(PyObject *self, PyObject *const *args, size_t nargsf, PyObject *kwnames)
{
    const FusedReward *f = (const FusedReward *)self;
    if (PyVectorcall_NARGS(nargsf) != 1 || kwnames != NULL) {
        PyErr_SetString(PyExc_TypeError, "a fused centre reward takes one argument, the percept");
        return NULL;
    }
    double m[4];
    if (unpack_percept(args[0], m) < 0)
        return NULL;
    double value;
    if (f->creature) {
        if (creature_value(f, row(f, 0, m), row(f, 1, m), &value) < 0)
            return NULL;
    }
    else {
        double d[4] = {row(f, 0, m), row(f, 1, m), row(f, 2, m), row(f, 3, m)};
        value = obstacle_value(f, d);
    }
    return PyFloat_FromDouble(value);
}

static int
unpack_candidate(PyObject *q, double *q1, double *q2)
{
    if (PyTuple_CheckExact(q) && PyTuple_GET_SIZE(q) == 2)
        return (as_double(PyTuple_GET_ITEM(q, 0), q1) < 0 || as_double(PyTuple_GET_ITEM(q, 1), q2) < 0) ? -1 : 0;
    PyObject *seq = PySequence_Fast(q, "a candidate action is a pair (q1, q2)");
    if (seq == NULL)
        return -1;
    int status = -1;
    if (PySequence_Fast_GET_SIZE(seq) != 2)
        PyErr_Format(PyExc_ValueError, "a candidate action is a pair (q1, q2), got %zd values",
                     PySequence_Fast_GET_SIZE(seq));
    else if (as_double(PySequence_Fast_GET_ITEM(seq, 0), q1) == 0 && as_double(PySequence_Fast_GET_ITEM(seq, 1), q2) == 0)
        status = 0;
    Py_DECREF(seq);
    return status;
}

/* f(m, candidates, now) = [r(L m + o + C q) - now for q in candidates] */
static PyObject *
gains_call(PyObject *self, PyObject *const *args, size_t nargsf, PyObject *kwnames)
{
    const FusedReward *f = (const FusedReward *)self;
    if (PyVectorcall_NARGS(nargsf) != 3 || kwnames != NULL) {
        PyErr_SetString(PyExc_TypeError, "fused action gains take three arguments: percept, candidates, now");
        return NULL;
    }
    double m[4], now;
    if (unpack_percept(args[0], m) < 0 || as_double(args[2], &now) < 0)
        return NULL;
    double b[4];
    int rows = f->creature ? 2 : 4; /* the creature reward reads the position only */
    for (int i = 0; i < rows; i++)
        b[i] = row(f, i, m);
    PyObject *candidates = PySequence_Fast(args[1], "the candidates are a sequence of pairs (q1, q2)");
    if (candidates == NULL)
        return NULL;
    Py_ssize_t n = PySequence_Fast_GET_SIZE(candidates);
    PyObject *gains = PyList_New(n);
    if (gains == NULL)
        goto fail;
    for (Py_ssize_t k = 0; k < n; k++) {
        double q1, q2, value;
        if (unpack_candidate(PySequence_Fast_GET_ITEM(candidates, k), &q1, &q2) < 0)
            goto fail;
        if (f->creature) {
            if (creature_value(f, b[0] + f->C[0][0] * q1 + f->C[0][1] * q2,
                               b[1] + f->C[1][0] * q1 + f->C[1][1] * q2, &value) < 0)
                goto fail;
        }
        else {
            double d[4];
            for (int i = 0; i < 4; i++)
                d[i] = b[i] + f->C[i][0] * q1 + f->C[i][1] * q2;
            value = obstacle_value(f, d);
        }
        PyObject *gain = PyFloat_FromDouble(value - now);
        if (gain == NULL)
            goto fail;
        PyList_SET_ITEM(gains, k, gain);
    }
    Py_DECREF(candidates);
    return gains;
fail:
    Py_DECREF(candidates);
    Py_XDECREF(gains);
    return NULL;
}

static void
fused_dealloc(PyObject *self)
{
    Py_XDECREF(((FusedReward *)self)->label);
    PyObject_Free(self);
}

static PyObject *
fused_repr(PyObject *self)
{
    return PyUnicode_FromFormat("<compiled fused reward: %U>", ((FusedReward *)self)->label);
}

static PyTypeObject FusedRewardType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "world._fused.FusedReward",
    .tp_doc = "A schema's fused affine reward; built by world.reward, called like its Python twin.",
    .tp_basicsize = sizeof(FusedReward),
    .tp_flags = Py_TPFLAGS_DEFAULT | Py_TPFLAGS_HAVE_VECTORCALL,
    .tp_vectorcall_offset = offsetof(FusedReward, vectorcall),
    .tp_call = PyVectorcall_Call,
    .tp_dealloc = fused_dealloc,
    .tp_repr = fused_repr,
};

/* Copy exactly `n` floats from the tuple `values` into `out`. */
static int
copy_floats(PyObject *values, const char *what, Py_ssize_t n, double *out)
{
    if (!PyTuple_Check(values) || PyTuple_GET_SIZE(values) != n) {
        PyErr_Format(PyExc_TypeError, "%s must be a tuple of %zd floats", what, n);
        return -1;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *x = PyTuple_GET_ITEM(values, i);
        if (!PyFloat_Check(x)) {
            PyErr_Format(PyExc_TypeError, "%s must be a tuple of %zd floats", what, n);
            return -1;
        }
        out[i] = PyFloat_AS_DOUBLE(x);
    }
    return 0;
}

static PyObject *
build(PyObject *args, int gains)
{
    PyObject *label, *linear, *offset, *action = NULL;
    int creature;
    double scale, weight;
    if (gains) {
        if (!PyArg_ParseTuple(args, "UpOOOdd:gains", &label, &creature, &linear, &offset, &action, &scale, &weight))
            return NULL;
    }
    else if (!PyArg_ParseTuple(args, "UpOOdd:centre", &label, &creature, &linear, &offset, &scale, &weight))
        return NULL;
    FusedReward *f = PyObject_New(FusedReward, &FusedRewardType);
    if (f == NULL)
        return NULL;
    f->vectorcall = gains ? gains_call : centre_call;
    Py_INCREF(label);
    f->label = label;
    f->creature = creature;
    f->scale = scale;
    f->weight = weight;
    memset(f->C, 0, sizeof f->C);
    if (copy_floats(linear, "linear", 16, &f->L[0][0]) < 0 || copy_floats(offset, "offset", 4, f->o) < 0
        || (gains && copy_floats(action, "action", 8, &f->C[0][0]) < 0)) {
        Py_DECREF(f);
        return NULL;
    }
    return (PyObject *)f;
}

static PyObject *
centre(PyObject *module, PyObject *args)
{
    return build(args, 0);
}

static PyObject *
gains(PyObject *module, PyObject *args)
{
    return build(args, 1);
}

static PyMethodDef methods[] = {
    {"centre", centre, METH_VARARGS,
     "centre(label, creature, linear16, offset4, scale, weight) -> f(m) = r(L m + o)"},
    {"gains", gains, METH_VARARGS,
     "gains(label, creature, linear16, offset4, action8, scale, weight) -> f(m, candidates, now)"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module_def = {
    PyModuleDef_HEAD_INIT,
    .m_name = "world._fused",
    .m_doc = "The fused affine rewards of world.reward, compiled (bitwise the same results).",
    .m_size = -1,
    .m_methods = methods,
};

PyMODINIT_FUNC
PyInit__fused(void)
{
    if (PyType_Ready(&FusedRewardType) < 0)
        return NULL;
    PyObject *math = PyImport_ImportModule("math");
    if (math == NULL)
        return NULL;
    math_hypot = PyObject_GetAttrString(math, "hypot");
    Py_DECREF(math);
    if (math_hypot == NULL)
        return NULL;
    return PyModule_Create(&module_def);
}
