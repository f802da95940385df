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
#include <math.h>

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

/* One leg of plant_feet, frame by frame, as contacts.py's numpy path does it (_leg_numpy): the leg
   swings about the hip toward the ankle target keeping the hip-to-ankle distance, raised to the floor
   where it would go under it, and is solved by two-bone IK where that moves the ankle by at least
   `neg`; then the toe is put at its length from the ankle toward its target, turned up about the
   ankle where it would be under the floor (where the toe's target or the ankle moved by `neg`). */
static double norm3(const double *v) { return sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); }

static void leg(double *pos, Py_ssize_t F, Py_ssize_t N, Py_ssize_t hip, Py_ssize_t knee, Py_ssize_t ankle,
                Py_ssize_t toe, const double *tA, const double *tT, double l1, double l2, double lt, double floor_a,
                double floor_t, double neg)
{
    const double lo = fabs(l1 - l2) + 1e-6, hi = (l1 + l2) * (1 - 1e-4);
    for (Py_ssize_t f = 0; f < F; f++) {
        double *P = pos + f * N * 3, *H = P + hip * 3, *K = P + knee * 3, *A = P + ankle * 3;
        const double *t = tA + f * 3;
        double A0[3] = {A[0], A[1], A[2]}, v[3], s[3], w[3];
        for (int c = 0; c < 3; c++) { v[c] = t[c] - H[c]; w[c] = A[c] - H[c]; }
        double reach = norm3(w), nv = norm3(v);
        double sc = reach / (nv > 1e-9 ? nv : 1e-9);
        for (int c = 0; c < 3; c++) s[c] = H[c] + v[c] * sc;
        if (s[1] < floor_a) s[1] = floor_a;
        double m[3] = {s[0] - A[0], s[1] - A[1], s[2] - A[2]};
        if (norm3(m) >= neg) {
            double e[3] = {s[0] - H[0], s[1] - H[1], s[2] - H[2]};
            double d0 = norm3(e), inv = 1.0 / (d0 > 1e-9 ? d0 : 1e-9);
            for (int c = 0; c < 3; c++) e[c] *= inv;
            double d = d0 < lo ? lo : (d0 > hi ? hi : d0);
            double a = (l1 * l1 - l2 * l2 + d * d) / (2 * d);
            double hh2 = l1 * l1 - a * a, hh = hh2 > 0 ? sqrt(hh2) : 0.0;
            double pl[3] = {K[0] - H[0], K[1] - H[1], K[2] - H[2]};
            double pr = pl[0] * e[0] + pl[1] * e[1] + pl[2] * e[2];
            for (int c = 0; c < 3; c++) pl[c] -= pr * e[c];
            double n = norm3(pl);
            if (n <= 1e-6) {  /* a straight leg: cross(e, +X), as the numpy path */
                pl[0] = 0.0; pl[1] = e[2]; pl[2] = -e[1];
            } else {
                double ni = 1.0 / (n > 1e-12 ? n : 1e-12);
                for (int c = 0; c < 3; c++) pl[c] *= ni;
            }
            for (int c = 0; c < 3; c++) {
                K[c] = H[c] + a * e[c] + hh * pl[c];
                A[c] = H[c] + d * e[c];
            }
        }
        if (toe < 0) continue;
        double *T = P + toe * 3;
        const double *tt = tT + f * 3;
        double dt[3] = {tt[0] - T[0], tt[1] - T[1], tt[2] - T[2]}, da[3] = {A[0] - A0[0], A[1] - A0[1], A[2] - A0[2]};
        if (norm3(dt) < neg && norm3(da) < neg) continue;
        double dd[3] = {tt[0] - A[0], tt[1] - A[1], tt[2] - A[2]};
        if (norm3(dd) < 1e-6) for (int c = 0; c < 3; c++) dd[c] = T[c] - A0[c];
        double nd = norm3(dd), k = lt / (nd > 1e-9 ? nd : 1e-9);
        for (int c = 0; c < 3; c++) dd[c] *= k;
        if (A[1] + dd[1] < floor_t) {
            double dy = floor_t - A[1];
            if (dy < -lt) dy = -lt;
            if (dy > lt) dy = lt;
            double hh2 = lt * lt - dy * dy, hh = hh2 > 0 ? sqrt(hh2) : 0.0;
            double hn = sqrt(dd[0] * dd[0] + dd[2] * dd[2]);
            double scl = hn > 1e-9 ? hh / hn : 0.0;
            dd[0] *= scl; dd[2] *= scl; dd[1] = dy;
        }
        for (int c = 0; c < 3; c++) T[c] = A[c] + dd[c];
    }
}

/* legs(pos, F, N, hip, knee, ankle, toe, tA, tT, l1, l2, lt, floor_a, floor_t, neg): in place */
static PyObject *legs(PyObject *self, PyObject *args)
{
    Py_buffer pos, tA, tT;
    Py_ssize_t F, N, hip, knee, ankle, toe;
    double l1, l2, lt, fa, ft, neg;
    (void)self;
    if (!PyArg_ParseTuple(args, "w*nnnnnny*y*dddddd", &pos, &F, &N, &hip, &knee, &ankle, &toe, &tA, &tT, &l1, &l2,
                          &lt, &fa, &ft, &neg)) return NULL;
    PyObject *out = NULL;
    if (pos.len < (Py_ssize_t)(F * N * 3 * sizeof(double)) || tA.len < (Py_ssize_t)(F * 3 * sizeof(double)) ||
        (toe >= 0 && tT.len < (Py_ssize_t)(F * 3 * sizeof(double))) || hip < 0 || knee < 0 || ankle < 0 ||
        hip >= N || knee >= N || ankle >= N || toe >= N) {
        PyErr_SetString(PyExc_ValueError, "legs: a buffer is smaller than its size, or a joint is out of range");
    } else {
        Py_BEGIN_ALLOW_THREADS
        leg((double *)pos.buf, F, N, hip, knee, ankle, toe, (const double *)tA.buf, (const double *)tT.buf, l1, l2,
            lt, fa, ft, neg);
        Py_END_ALLOW_THREADS
        out = Py_None;
        Py_INCREF(out);
    }
    PyBuffer_Release(&pos); PyBuffer_Release(&tA); PyBuffer_Release(&tT);
    return out;
}

static PyMethodDef methods[] = {
    {"penta", penta, METH_VARARGS, "Solve a symmetric positive-definite pentadiagonal system in place."},
    {"legs", legs, METH_VARARGS, "One leg of the foot planting, frame by frame, in place."},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_plant", NULL, -1, methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__plant(void) { return PyModule_Create(&module); }
