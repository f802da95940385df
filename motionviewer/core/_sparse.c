/* The exact sparse component step: the kernel behind motionviewer.core.decomposition.exact_components.
 *
 * For fixed weights (G = W^T W, B = W^T X), the best C with n_keep non-zero groups separates by
 * group: for every subset S of the K components (enumerated by the caller, parents before
 * children) the gain of S on a column b is ||L_S^-1 b_S||^2 with L_S L_S^T = G_SS. Along a chain
 * of prefixes the whitened coordinates follow one recurrence,
 *
 *     z_S(b) = (b[k] - sum_t l_S[t] z_{S_t}(b)) / d_S,     S = parent + {k}, S_t its prefixes,
 *
 * where l_S = L_parent^-1 G[parent, k] is itself z of the prefixes applied to G's column k and d_S
 * the Schur complement's root. So each subset costs |S| multiply-adds per column (the numpy path
 * multiplies by a full row of L_S^-1, K of them, and pays a call per level). The gains of every
 * size are kept per group (their maximum and its first subset), the budget is shared by an exact
 * dynamic programme over the groups (ties to the smaller count, then to the smaller total, as
 * decomposition._allocate_dp), and each chosen subset's least-squares problem is solved by a
 * Cholesky factorisation.
 *
 * Every buffer is allocated by the caller (numpy, after its size is known), so nothing here can
 * run out of memory; the Python side checks every shape before the call.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

typedef struct {
    const double *G, *B;          /* (K, K), (K, D) */
    Py_ssize_t K, D, group, ng, n_keep, r_max, n;
    const int64_t *size, *last, *chain;   /* per subset: |S|, last element, prefixes (n, K) */
    double *Z, *L, *invd, *gain;  /* (n, D), (n, K), (n), (n, ng) */
    double *best;                 /* (ng, r_max + 1) */
    int64_t *arg;                 /* (ng, r_max + 1) */
    double *val, *nval;           /* (n_keep + 1) each */
    int64_t *choice, *alloc;      /* (ng, n_keep + 1), (ng) */
    double *C;                    /* (K, D) out */
    double ridge;
} Job;

static const double TINY = 1e-12;

#if defined(__GNUC__) && defined(__x86_64__)
/* one build for every x86-64: the AVX2 path is chosen at import where the CPU has it */
#define MV_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define MV_CLONES
#endif

/* z -= c * zq over d entries (rows of Z never overlap) */
static inline void axpy(double *restrict z, const double *restrict zq, double c, Py_ssize_t d)
{
    for (Py_ssize_t t = 0; t < d; t++) z[t] -= c * zq[t];
}

/* whitened coordinates, gains and the per-size maxima of every subset */
MV_CLONES static void gains(Job *J)
{
    const Py_ssize_t K = J->K, D = J->D, ng = J->ng, R1 = J->r_max + 1, grp = J->group;
    double dmax = 0.0;
    for (Py_ssize_t k = 0; k < K; k++) dmax = fmax(dmax, J->G[k * K + k]);
    const double single_floor = TINY * fmax(dmax, TINY);
    for (Py_ssize_t j = 0; j < ng * R1; j++) { J->best[j] = 0.0; J->arg[j] = -1; }
    for (Py_ssize_t i = 0; i < J->n; i++) {
        const Py_ssize_t r = J->size[i], k = J->last[i];
        const int64_t *ch = J->chain + i * K;         /* ch[0..r-2]: prefixes, ch[r-1] = i */
        double *l = J->L + i * K, *z = J->Z + i * D, *g = J->gain + i * ng;
        const double gkk = J->G[k * K + k];
        double inv;
        if (r == 1) {
            inv = gkk > single_floor ? 1.0 / sqrt(gkk) : 0.0;
        } else {
            double schur = gkk;
            for (Py_ssize_t t = 0; t < r - 1; t++) {
                const Py_ssize_t q = ch[t];
                const double *lq = J->L + q * K;
                double v = J->G[J->last[q] * K + k];
                for (Py_ssize_t s = 0; s < t; s++) v -= lq[s] * l[s];
                l[t] = v * J->invd[q];
                schur -= l[t] * l[t];
            }
            inv = schur > 1e-10 * fmax(gkk, TINY) ? 1.0 / sqrt(schur) : 0.0;
        }
        J->invd[i] = inv;
        memcpy(z, J->B + k * D, (size_t)D * sizeof(double));
        for (Py_ssize_t t = 0; t < r - 1; t++) axpy(z, J->Z + ch[t] * D, l[t], D);
        for (Py_ssize_t d = 0; d < D; d++) z[d] *= inv;
        const double *gp = r > 1 ? J->gain + ch[r - 2] * ng : NULL;
        for (Py_ssize_t j = 0; j < ng; j++) {
            double s = gp ? gp[j] : 0.0;
            for (Py_ssize_t c = 0; c < grp; c++) s += z[j * grp + c] * z[j * grp + c];
            g[j] = s;
            double *b = J->best + j * R1 + r;
            if (J->arg[j * R1 + r] < 0 || s > *b) { *b = s; J->arg[j * R1 + r] = i; }
        }
    }
}

/* the exact allocation (decomposition._allocate_dp): alloc[j] components for group j */
MV_CLONES static void allocate(Job *J)
{
    const Py_ssize_t ng = J->ng, R1 = J->r_max + 1;
    Py_ssize_t budget = J->n_keep;
    if (budget > ng * (R1 - 1)) budget = ng * (R1 - 1);
    for (Py_ssize_t b = 0; b <= budget; b++) J->val[b] = -INFINITY;
    J->val[0] = 0.0;
    for (Py_ssize_t j = 0; j < ng; j++) {
        const double *gj = J->best + j * R1;
        int64_t *cj = J->choice + j * (budget + 1);
        for (Py_ssize_t b = 0; b <= budget; b++) {
            double top = -INFINITY;
            int64_t arg = 0;
            for (Py_ssize_t r = 0; r < R1 && r <= b; r++) {
                const double v = J->val[b - r] + gj[r];
                if (v > top) { top = v; arg = r; }
            }
            J->nval[b] = top;
            cj[b] = arg;
        }
        memcpy(J->val, J->nval, (size_t)(budget + 1) * sizeof(double));
    }
    Py_ssize_t rem = 0;
    for (Py_ssize_t b = 1; b <= budget; b++) if (J->val[b] > J->val[rem]) rem = b;
    for (Py_ssize_t j = ng - 1; j >= 0; j--) {
        const int64_t r = J->choice[j * (budget + 1) + rem];
        J->alloc[j] = r;
        rem -= r;
    }
}

/* each group's chosen subset: solve (G_SS + ridge) c = B_S for its columns into C */
static void solve(Job *J)
{
    const Py_ssize_t K = J->K, D = J->D, grp = J->group, R1 = J->r_max + 1;
    double Lc[16 * 16], y[16];
    int64_t S[16];
    memset(J->C, 0, (size_t)(K * D) * sizeof(double));
    for (Py_ssize_t j = 0; j < J->ng; j++) {
        const Py_ssize_t r = J->alloc[j];
        if (r <= 0) continue;
        const Py_ssize_t i = J->arg[j * R1 + r];
        const int64_t *ch = J->chain + i * K;
        for (Py_ssize_t t = 0; t < r; t++) S[t] = J->last[ch[t]];
        for (Py_ssize_t a = 0; a < r; a++) {           /* Cholesky of G_SS + ridge I */
            for (Py_ssize_t b = 0; b <= a; b++) {
                double v = J->G[S[a] * K + S[b]] + (a == b ? J->ridge : 0.0);
                for (Py_ssize_t s = 0; s < b; s++) v -= Lc[a * 16 + s] * Lc[b * 16 + s];
                if (a == b) Lc[a * 16 + a] = sqrt(fmax(v, TINY * J->ridge));
                else Lc[a * 16 + b] = v / Lc[b * 16 + b];
            }
        }
        for (Py_ssize_t c = 0; c < grp; c++) {
            const Py_ssize_t col = j * grp + c;
            for (Py_ssize_t a = 0; a < r; a++) {
                double v = J->B[S[a] * D + col];
                for (Py_ssize_t s = 0; s < a; s++) v -= Lc[a * 16 + s] * y[s];
                y[a] = v / Lc[a * 16 + a];
            }
            for (Py_ssize_t a = r - 1; a >= 0; a--) {
                double v = y[a];
                for (Py_ssize_t s = a + 1; s < r; s++) v -= Lc[s * 16 + a] * y[s];
                y[a] = v / Lc[a * 16 + a];
            }
            for (Py_ssize_t a = 0; a < r; a++) J->C[S[a] * D + col] = y[a];
        }
    }
}

static PyObject *step(PyObject *self, PyObject *args)
{
    Py_buffer G, B, size, last, chain, Z, L, invd, gain, best, arg, val, nval, choice, alloc, C;
    Job J;
    if (!PyArg_ParseTuple(args, "y*y*nnnnnny*y*y*w*w*w*w*w*w*w*w*w*w*w*d", &G, &B, &J.K, &J.D, &J.group,
                          &J.n_keep, &J.r_max, &J.n, &size, &last, &chain, &Z, &L, &invd, &gain, &best,
                          &arg, &val, &nval, &choice, &alloc, &C, &J.ridge))
        return NULL;
    J.ng = J.D / J.group;
    J.G = G.buf; J.B = B.buf; J.size = size.buf; J.last = last.buf; J.chain = chain.buf;
    J.Z = Z.buf; J.L = L.buf; J.invd = invd.buf; J.gain = gain.buf; J.best = best.buf; J.arg = arg.buf;
    J.val = val.buf; J.nval = nval.buf; J.choice = choice.buf; J.alloc = alloc.buf; J.C = C.buf;
    Py_BEGIN_ALLOW_THREADS
    gains(&J);
    allocate(&J);
    solve(&J);
    Py_END_ALLOW_THREADS
    Py_buffer *all[] = {&G, &B, &size, &last, &chain, &Z, &L, &invd, &gain, &best, &arg, &val, &nval, &choice,
                        &alloc, &C};
    for (size_t t = 0; t < sizeof(all) / sizeof(all[0]); t++) PyBuffer_Release(all[t]);
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"step", step, METH_VARARGS, "Exact sparse component step (see motionviewer.core.decomposition)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_sparse", NULL, -1, methods};

PyMODINIT_FUNC PyInit__sparse(void) { return PyModule_Create(&module); }
