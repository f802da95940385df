/* Exact DTW by anti-diagonals: the kernel behind motionviewer.core.dtw_kernel.
 *
 * Cells (i, j) with the same i + j = k do not depend on each other, so one anti-diagonal is a
 * loop without a carried dependency that the compiler vectorises (a row-by-row loop carries
 * D[i][j-1] from cell to cell and runs at the latency of an add and a min). Three diagonals of
 * the accumulated cost are kept, indexed by row i (slot i + 1; slot 0 stands for row -1), and a
 * uint8 direction per cell of the band (0 diagonal, 1 up (i-1, j), 2 left (i, j-1)), chosen
 * exactly as the numpy oracle's backtrack does: the first minimum of (diagonal, up, left).
 *
 * Every buffer is allocated by the caller (numpy, after a size check), so nothing here can run
 * out of memory. The Python side (dtw_kernel.py) computes each diagonal's row range and offset.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "_portable.h"

#if defined(__GNUC__) && defined(__x86_64__)
/* one build for every x86-64: the AVX2 diagonal is chosen at import where the CPU has AVX2 (the
   target attribute and __builtin_cpu_supports need no ifunc: GCC and Clang on any OS) */
#define MV_X86 1
#else
/* MSVC and other CPUs: the scalar diagonal, which the compiler vectorises as it can */
#define MV_X86 0
#endif
#if MV_HAVE_CLONES
#define MV_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define MV_CLONES
#endif

typedef struct {
    const double *aT;   /* (d, n): A transposed, so that a diagonal reads rows contiguously */
    const double *bR;   /* (d, m): B transposed and reversed in time: b[j] is bR[m - 1 - j] */
    Py_ssize_t n, m, d;
    const int64_t *ilo, *ihi, *off;  /* per diagonal: first and last row, offset in dirs */
    int open_end;       /* B's first and last matched frames free */
    double *buf;        /* 3 * (n + 2) */
    double *cbuf;       /* n: local costs of one diagonal (d > 1) */
    uint8_t *dirs;      /* the band's cells, diagonal after diagonal (NULL: cost only) */
} Job;

/* local costs of diagonal k, rows lo..hi, into c[lo..hi] */
MV_CLONES static void local_cost(const Job *J, Py_ssize_t k, Py_ssize_t lo, Py_ssize_t hi, double *c)
{
    const Py_ssize_t n = J->n, m = J->m, shift = m - 1 - k;  /* bR index of row i is i + shift */
    for (Py_ssize_t i = lo; i <= hi; i++) c[i] = 0.0;
    for (Py_ssize_t t = 0; t < J->d; t++) {
        const double *a = J->aT + t * n, *b = J->bR + t * m + shift;
        for (Py_ssize_t i = lo; i <= hi; i++) {
            const double x = a[i] - b[i];
            c[i] += x * x;
        }
    }
}

/* one diagonal: cur[i+1] = c + min(diag p2[i], up p1[i], left p1[i+1]) and its direction; the
   local cost is c[i], or (a[i] - b[i])^2 when c is NULL (d = 1, fused) */
static void diagonal_scalar(const double *a, const double *b, const double *c, const double *p2,
                            const double *p1, double *cur, uint8_t *dir, Py_ssize_t lo, Py_ssize_t hi)
{
    for (Py_ssize_t i = lo; i <= hi; i++) {
        const double dg = p2[i], up = p1[i], le = p1[i + 1];
        double x = c ? 0.0 : a[i] - b[i], best = dg;
        uint8_t w = 0;
        if (up < best) { best = up; w = 1; }
        if (le < best) { best = le; w = 2; }
        cur[i + 1] = (c ? c[i] : x * x) + best;
        if (dir) dir[i - lo] = w;
    }
}

#if MV_X86
#include <immintrin.h>

/* direction bytes of 4 lanes from the two comparison masks: lane l is 2 if le won, else 1 if up won */
static uint32_t dir_lut[256];

static void init_lut(void)
{
    for (int k = 0; k < 256; k++) {
        uint32_t code = 0;
        for (int l = 0; l < 4; l++) {
            const uint32_t w = (k >> (4 + l)) & 1 ? 2 : (k >> l) & 1 ? 1 : 0;
            code |= w << (8 * l);
        }
        dir_lut[k] = code;
    }
}

/* the same, four cells at a time (the compiler does not vectorise the byte stores by itself) */
__attribute__((target("avx2"))) static void diagonal_avx2(const double *a, const double *b, const double *c,
                                                           const double *p2, const double *p1, double *cur,
                                                           uint8_t *dir, Py_ssize_t lo, Py_ssize_t hi)
{
    Py_ssize_t i = lo;
    for (; i + 3 <= hi; i += 4) {
        const __m256d dg = _mm256_loadu_pd(p2 + i), up = _mm256_loadu_pd(p1 + i), le = _mm256_loadu_pd(p1 + i + 1);
        __m256d cc;
        if (c) {
            cc = _mm256_loadu_pd(c + i);
        } else {
            const __m256d x = _mm256_sub_pd(_mm256_loadu_pd(a + i), _mm256_loadu_pd(b + i));
            cc = _mm256_mul_pd(x, x);
        }
        const __m256d m1 = _mm256_cmp_pd(up, dg, _CMP_LT_OQ);
        __m256d best = _mm256_blendv_pd(dg, up, m1);
        const __m256d m2 = _mm256_cmp_pd(le, best, _CMP_LT_OQ);
        best = _mm256_blendv_pd(best, le, m2);
        _mm256_storeu_pd(cur + i + 1, _mm256_add_pd(cc, best));
        if (dir) {
            const uint32_t code = dir_lut[_mm256_movemask_pd(m1) | (_mm256_movemask_pd(m2) << 4)];
            memcpy(dir + i - lo, &code, 4);
        }
    }
    if (i <= hi) diagonal_scalar(a, b, c, p2, p1, cur, dir ? dir + (i - lo) : NULL, i, hi);
}
#endif

static int use_avx2 = 0;

static void diagonal(const double *a, const double *b, const double *c, const double *p2, const double *p1,
                     double *cur, uint8_t *dir, Py_ssize_t lo, Py_ssize_t hi)
{
#if MV_X86
    if (use_avx2) { diagonal_avx2(a, b, c, p2, p1, cur, dir, lo, hi); return; }
#endif
    diagonal_scalar(a, b, c, p2, p1, cur, dir, lo, hi);
}

/* the forward pass; returns the end cost and sets *jend (B's last matched frame) */
static double forward(const Job *J, Py_ssize_t *jend)
{
    const Py_ssize_t n = J->n, m = J->m, w = n + 2, K = n + m - 1;
    const double inf = INFINITY, start = J->open_end ? 0.0 : inf;
    double *B = J->buf, best_end = inf;
    for (Py_ssize_t s = 0; s < 3 * w; s++) B[s] = inf;
    B[1 * w + 0] = 0.0;    /* diagonal -2 (slot (k + 3) % 3 = 1): the origin D(-1, -1) */
    B[2 * w + 0] = start;  /* diagonal -1: D(-1, 0) is free with an open begin */
    *jend = m - 1;
    for (Py_ssize_t k = 0; k < K; k++) {
        const Py_ssize_t lo = J->ilo[k], hi = J->ihi[k];
        double *cur = B + (k % 3) * w, *p1 = B + ((k + 2) % 3) * w, *p2 = B + ((k + 1) % 3) * w;
        if (lo > hi) continue;
        const double *c = NULL, *a = J->aT, *b = J->bR + (m - 1 - k);  /* b[i] is B's frame k - i */
        if (J->d > 1) {
            local_cost(J, k, lo, hi, J->cbuf);
            c = J->cbuf;
        }
        diagonal(a, b, c, p2, p1, cur, J->dirs ? J->dirs + J->off[k] : NULL, lo, hi);
        /* the slots just outside this diagonal are read by the next two: row -1 is free with an
           open begin, everything else outside the band is unreachable */
        cur[lo] = lo == 0 ? start : inf;
        cur[hi + 2] = inf;
        if (hi == n - 1) {
            const double e = cur[n];
            if (!J->open_end && k == K - 1) best_end = e;
            else if (J->open_end && e < best_end) { best_end = e; *jend = k - (n - 1); }
        }
    }
    return best_end;
}

/* backtrack from (n - 1, jend) into path (pairs, written from the end); returns the step count */
static Py_ssize_t backtrack(const Job *J, Py_ssize_t jend, int64_t *path, Py_ssize_t cap)
{
    Py_ssize_t i = J->n - 1, j = jend, s = cap;
    for (;;) {
        if (s == 0) return -1;
        s--;
        path[2 * s] = i;
        path[2 * s + 1] = j;
        if (i == 0 && j == 0) break;
        const Py_ssize_t k = i + j;
        const uint8_t w = J->dirs[J->off[k] + i - J->ilo[k]];
        if (i == 0 && (J->open_end ? w != 2 : j == 0)) break;
        if (w == 0) { i--; j--; }
        else if (w == 1) i--;
        else j--;
        if (i < 0 || j < 0) return -1;
    }
    const Py_ssize_t steps = cap - s;
    memmove(path, path + 2 * s, (size_t)steps * 2 * sizeof(int64_t));
    return steps;
}

/* _dtw.run(aT, bR, n, m, d, ilo, ihi, off, open_end, buf, cbuf, dirs or None, path or None)
   -> (cost, jend, steps) */
static PyObject *run(PyObject *Py_UNUSED(self), PyObject *args)
{
    Py_buffer aT, bR, ilo, ihi, off, buf, cbuf, dirs = {0}, path = {0};
    Py_ssize_t n, m, d;
    int open_end;
    PyObject *dirs_o, *path_o;
    if (!PyArg_ParseTuple(args, "y*y*nnny*y*y*pw*w*OO", &aT, &bR, &n, &m, &d, &ilo, &ihi, &off, &open_end,
                          &buf, &cbuf, &dirs_o, &path_o))
        return NULL;
    int with_path = dirs_o != Py_None;
    PyObject *res = NULL;
    if (with_path) {
        if (PyObject_GetBuffer(dirs_o, &dirs, PyBUF_WRITABLE) < 0) goto done;
        if (PyObject_GetBuffer(path_o, &path, PyBUF_WRITABLE) < 0) { PyBuffer_Release(&dirs); goto done; }
    }
    /* the Python side sized every buffer; check again so a misuse is an error, not a crash */
    if (aT.len < (Py_ssize_t)(n * d * 8) || bR.len < (Py_ssize_t)(m * d * 8) || buf.len < (Py_ssize_t)(3 * (n + 2) * 8)
        || cbuf.len < (Py_ssize_t)(n * 8) || ilo.len < (Py_ssize_t)((n + m - 1) * 8) || ihi.len < ilo.len
        || off.len < ilo.len || (with_path && path.len < (Py_ssize_t)((n + m) * 16))) {
        PyErr_SetString(PyExc_ValueError, "dtw kernel: a buffer is smaller than the sizes given");
    } else {
        Job J = {aT.buf, bR.buf, n, m, d, ilo.buf, ihi.buf, off.buf, open_end, buf.buf, cbuf.buf,
                 with_path ? dirs.buf : NULL};
        Py_ssize_t jend = m - 1, steps = 0;
        double cost;
        Py_BEGIN_ALLOW_THREADS
        cost = forward(&J, &jend);
        if (with_path && isfinite(cost)) steps = backtrack(&J, jend, path.buf, n + m);
        Py_END_ALLOW_THREADS
        res = Py_BuildValue("dnn", cost, jend, steps);
    }
    if (with_path) { PyBuffer_Release(&dirs); PyBuffer_Release(&path); }
done:
    PyBuffer_Release(&aT); PyBuffer_Release(&bR); PyBuffer_Release(&ilo); PyBuffer_Release(&ihi);
    PyBuffer_Release(&off); PyBuffer_Release(&buf); PyBuffer_Release(&cbuf);
    return res;
}

static PyMethodDef methods[] = {
    {"run", run, METH_VARARGS, "Exact DTW by anti-diagonals (see motionviewer.core.dtw_kernel)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_dtw", NULL, -1, methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__dtw(void)
{
#if MV_X86
    init_lut();
    __builtin_cpu_init();
    use_avx2 = __builtin_cpu_supports("avx2");
#endif
    return PyModule_Create(&module);
}
