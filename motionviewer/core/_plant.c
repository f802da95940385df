/* Symmetric positive-definite pentadiagonal systems, several right-hand sides: the kernel behind
 * motionviewer.core.contacts.plant_corrections (the footskate clean-up solves one a foot, on every
 * alpha change; a Python loop over the frames took milliseconds, scipy's banded solver costs the
 * command line 150 ms of import).
 *
 * LDL^T without pivoting (the matrix is positive definite: a positive diagonal term plus sums of
 * squares), with L unit lower triangular of bandwidth 2. Every buffer is the caller's (numpy), so
 * nothing here allocates; b is overwritten with the solution. Plain C99, no compiler extension.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

static void solve(const double *d0, const double *o1, const double *o2, double *b, double *D, double *l1,
                  double *l2, Py_ssize_t n, Py_ssize_t r)
{
    for (Py_ssize_t j = 0; j < n; j++) {
        double dj = d0[j];
        if (j >= 1) dj -= l1[j - 1] * l1[j - 1] * D[j - 1];
        if (j >= 2) dj -= l2[j - 2] * l2[j - 2] * D[j - 2];
        D[j] = dj;
        if (j + 1 < n) {
            double v = o1[j];
            if (j >= 1) v -= l2[j - 1] * l1[j - 1] * D[j - 1];
            l1[j] = v / dj;
        }
        if (j + 2 < n) l2[j] = o2[j] / dj;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        double *bi = b + i * r;
        if (i >= 1) { const double *p = b + (i - 1) * r; const double c = l1[i - 1]; for (Py_ssize_t k = 0; k < r; k++) bi[k] -= c * p[k]; }
        if (i >= 2) { const double *p = b + (i - 2) * r; const double c = l2[i - 2]; for (Py_ssize_t k = 0; k < r; k++) bi[k] -= c * p[k]; }
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        double *bi = b + i * r;
        const double c = 1.0 / D[i];
        for (Py_ssize_t k = 0; k < r; k++) bi[k] *= c;
    }
    for (Py_ssize_t i = n - 1; i >= 0; i--) {
        double *bi = b + i * r;
        if (i + 1 < n) { const double *p = b + (i + 1) * r; const double c = l1[i]; for (Py_ssize_t k = 0; k < r; k++) bi[k] -= c * p[k]; }
        if (i + 2 < n) { const double *p = b + (i + 2) * r; const double c = l2[i]; for (Py_ssize_t k = 0; k < r; k++) bi[k] -= c * p[k]; }
    }
}

/* penta(d0, o1, o2, b, D, l1, l2, n, r): solve in place; sizes checked by the caller */
static PyObject *penta(PyObject *self, PyObject *args)
{
    Py_buffer d0, o1, o2, b, D, l1, l2;
    Py_ssize_t n, r;
    (void)self;
    if (!PyArg_ParseTuple(args, "y*y*y*w*w*w*w*nn", &d0, &o1, &o2, &b, &D, &l1, &l2, &n, &r)) return NULL;
    PyObject *out = NULL;
    if (d0.len < (Py_ssize_t)(n * sizeof(double)) || b.len < (Py_ssize_t)(n * r * sizeof(double)) ||
        D.len < (Py_ssize_t)(n * sizeof(double)) || (n > 1 && (o1.len < (Py_ssize_t)((n - 1) * sizeof(double)) ||
        l1.len < (Py_ssize_t)((n - 1) * sizeof(double)))) || (n > 2 && (o2.len < (Py_ssize_t)((n - 2) * sizeof(double)) ||
        l2.len < (Py_ssize_t)((n - 2) * sizeof(double))))) {
        PyErr_SetString(PyExc_ValueError, "penta: a buffer is smaller than its size");
    } else {
        Py_BEGIN_ALLOW_THREADS
        solve((const double *)d0.buf, (const double *)o1.buf, (const double *)o2.buf, (double *)b.buf,
              (double *)D.buf, (double *)l1.buf, (double *)l2.buf, n, r);
        Py_END_ALLOW_THREADS
        out = Py_None;
        Py_INCREF(out);
    }
    PyBuffer_Release(&d0); PyBuffer_Release(&o1); PyBuffer_Release(&o2); PyBuffer_Release(&b);
    PyBuffer_Release(&D); PyBuffer_Release(&l1); PyBuffer_Release(&l2);
    return out;
}

static PyMethodDef methods[] = {
    {"penta", penta, METH_VARARGS, "Solve a symmetric positive-definite pentadiagonal system in place."},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_plant", NULL, -1, methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__plant(void) { return PyModule_Create(&module); }
