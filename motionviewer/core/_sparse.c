/* The exact sparse component step, and the exact solver's iterations around it: the kernels behind
 * motionviewer.core.decomposition.exact_components and decomposition._ExactRun.
 *
 * For fixed weights (G = W^T W, B = W^T X), the best C with n_keep non-zero groups separates by
 * group: for every subset S of the K components (enumerated by the caller, sizes in order) the
 * gain of S on a column b is ||L_S^-1 b_S||^2 with L_S L_S^T = G_SS. Along a chain of prefixes
 * the whitened coordinates follow one recurrence,
 *
 *     z_S(b) = (b[k] - sum_t l_S[t] z_{S_t}(b)) / d_S,     S = parent + {k}, S_t its prefixes,
 *
 * where l_S = L_parent^-1 G[parent, k] and d_S is the Schur complement's root; all but the last
 * term of that sum are those of U = S without its second-to-last element (see gains()), so a
 * subset costs one multiply-add per column (the numpy path multiplies by a full row of L_S^-1, K
 * of them, and pays a call per level). The gains of every size are kept per group (their maximum
 * and its first subset), the budget is shared by an exact dynamic programme over the groups (ties
 * to the smaller count, as decomposition._allocate_dp), and each chosen subset's least-squares
 * problem is solved by a Cholesky factorisation.
 *
 * step() takes its buffers from the caller (numpy, after every shape is checked); run() allocates
 * one workspace per call and reports MemoryError where that fails.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "_portable.h"

typedef struct {
    const double *G, *B;          /* (K, K), (K, D) */
    Py_ssize_t K, D, group, ng, n_keep, r_max, n;
    const int64_t *size, *last, *chain;   /* per subset: |S|, last element, prefixes (n, K) */
    const int64_t *uncle;         /* per subset: the subset without its second-to-last element */
    const int64_t *grand;         /* per subset: the subset without its third-to-last element */
    double *Z, *invd, *gain;      /* (n, grp * ngp) unscaled coordinates, (n), (n, ngp) */
    double *V, *lc;               /* (n) each: G[a, k] less the inner product of the rows of L, and
                                   * the last entry of the subset's row of L (coefficients()) */
    double *best;                 /* (ng, r_max + 1) */
    double *schur, *coef, *top;   /* (n), (n), (ngp): Schur complements, recurrence coefficients,
                                   * a size's running maxima (ngp: the groups padded to 4) */
    int64_t *topi;                /* (ngp): where those maxima are */
    int64_t *arg;                 /* (ng, r_max + 1) */
    double *val, *nval;           /* (n_keep + 1) each */
    int64_t *choice, *alloc;      /* (ng, n_keep + 1), (ng) */
    double *C;                    /* (K, D) out */
    double ridge;
    /* optional (NULL: every group at every size, in order): the group in each lane (ngp; -1 for
     * padding) and, per size (r_max + 1), how many chunks of 4 lanes are computed; the lanes are
     * ordered so that each size's groups come first (run_components) */
    const int64_t *lane, *chunks;
} Job;

static const double TINY = 1e-12;

/* fmax(x, y) for a y that is never NaN (a NaN x gives y, as fmax does), inlined: in the functions
 * built for the baseline CPU, fmax is a call through the PLT, and coefficients() made one per
 * subset (the gains pass, kernel alone: 29.0 -> 28.0 us) */
static MV_INLINE double max_floor(double x, double y) { return x > y ? x : y; }

#if MV_HAVE_CLONES
/* one build for every x86-64: the AVX2 path is chosen at import where the CPU has it */
#define MV_CLONES __attribute__((target_clones("arch=x86-64-v3", "default")))
#else
#define MV_CLONES
#endif

/* whitened coordinates, gains and the per-size maxima of every subset
 *
 * Z holds each subset's unscaled coordinate u_S = d_S z_S. Of the sum b[k] - sum_t l_T[t] z_{T_t}
 * that gives u_T, every term but the last is u_U's, with U = T without its second-to-last element
 * (same last element k, same first r - 2 prefixes and coefficients), so
 *
 *     u_T = u_U - (l_T[r-2] / d_parent) u_parent,
 *
 * one multiply-add per column and subset instead of r - 1. l_T and the Schur complement d_T^2
 * continue U's the same way. The gain of T on a group is its parent's plus d_T^-2 times the
 * squares of u_T over the group's columns.
 *
 * T's new coefficient is l_T[r-2] = v_T / d_parent with v_T = G[a, k] - sum_{s < r-2} l_p[s] l_q[s]
 * (a its second-to-last element, p = T without k, q = U). The rows l_p and l_q agree with those
 * of T' = T without its third-to-last element (its own p' and q') in every entry but their last,
 * which are p's and q's own new coefficients, so v_T = v_T' - l_p[r-3] l_q[r-3]: the same
 * sequential sum, stopped one term earlier and continued, hence the same value to the bit, in
 * one multiply-add where it took r - 2 plus a copy of the row (this pass 5.1 -> 3.2-3.5 us a step
 * on the Bandai walks, one timed build). Only v and the last coefficient are kept per subset, not
 * rows of L.
 *
 * Two passes: the scalar one (coefficients, Schur complements: a few flops per subset, all
 * latency) and the vector one (D columns per subset, subset_pass below, which gives the layout),
 * so each is a tight loop the compiler and the CPU can pipeline. */
static void coefficients(Job *J)
{
    const Py_ssize_t K = J->K;
    double dmax = 0.0;
    for (Py_ssize_t k = 0; k < K; k++) dmax = fmax(dmax, J->G[k * K + k]);
    const double single_floor = TINY * fmax(dmax, TINY);
    for (Py_ssize_t i = 0; i < J->n; i++) {
        const Py_ssize_t r = J->size[i], k = J->last[i];
        const double gkk = J->G[k * K + k];
        if (r == 1) {
            J->schur[i] = gkk;
            J->invd[i] = gkk > single_floor ? 1.0 / sqrt(gkk) : 0.0;
            J->coef[i] = 0.0;
            continue;
        }
        const Py_ssize_t p = J->chain[i * K + r - 2], q = J->uncle[i];
        const double v = r == 2 ? J->G[J->last[p] * K + k] : J->V[J->grand[i]] - J->lc[p] * J->lc[q];
        J->V[i] = v;
        const double c = v * J->invd[p];
        J->lc[i] = c;
        const double schur = J->schur[q] - c * c;
        J->schur[i] = schur;
        J->invd[i] = schur > 1e-10 * max_floor(gkk, TINY) ? 1.0 / sqrt(schur) : 0.0;
        J->coef[i] = c * J->invd[p];
    }
}

/* one subset of size > 1: u_T = u_U - a u_parent, its gains and the running maxima of its size,
 * in one pass over the groups. Coordinates are stored in chunks of 4 groups, plane by plane within
 * a chunk ((j / 4) * grp + t) * 4 + j % 4, so each chunk is grp contiguous vectors: one base
 * register per array and constant offsets (no spills), and the maxima are updated with masks, not
 * a branch (which mispredicts). grp is a constant in each inlined copy, and so is store: 0 for the
 * largest size, whose coordinates and gains no subset reads (a tenth less time in this pass). */
static MV_FORCE_INLINE void subset_pass(
    double *MV_RESTRICT u, double *MV_RESTRICT g, const double *MV_RESTRICT uu, const double *MV_RESTRICT up,
    const double *MV_RESTRICT gp, double a, double inv2, double *MV_RESTRICT top, int64_t *MV_RESTRICT at, int64_t i,
    Py_ssize_t ngp, const int grp, const int store)
{
    for (Py_ssize_t q = 0; q < ngp; q += 4) {
        double s[4] = {0.0, 0.0, 0.0, 0.0};
        for (int t = 0; t < grp; t++) {
            const Py_ssize_t o = q * grp + t * 4;
            for (int l = 0; l < 4; l++) {
                const double v = uu[o + l] - a * up[o + l];
                if (store) u[o + l] = v;
                s[l] += v * v;
            }
        }
        for (int l = 0; l < 4; l++) {
            const double x = gp[q + l] + inv2 * s[l];
            if (store) g[q + l] = x;
            const double tp = top[q + l];
            const int64_t m = -(int64_t)(x > tp);          /* all ones where x is larger */
            top[q + l] = x > tp ? x : tp;
            at[q + l] = (at[q + l] & ~m) | (i & m);
        }
    }
}

/* a size's maxima into its column of best, for `width` lanes from lane l0 (top and at start there) */
static MV_INLINE void flush(Job *J, Py_ssize_t level, const double *top, const int64_t *at, Py_ssize_t l0,
                         Py_ssize_t width)
{
    const Py_ssize_t R1 = J->r_max + 1;
    for (Py_ssize_t l = 0; l < width; l++) {
        const Py_ssize_t L = l0 + l, j = J->lane ? J->lane[L] : (L < J->ng ? L : -1);
        if (j < 0) continue;
        J->best[j * R1 + level] = top[l];
        J->arg[j * R1 + level] = at[l];
    }
}

/* the vector pass, after coefficients(), over the subsets from i0 on and the lanes from chunk c0:
 * nch chunks at every size, or (nch = 0) J->chunks[r] of them, or every chunk where J->chunks is
 * NULL. From i0 = 0 it is the whole pass; run_components() also takes one chunk on from a size
 * it stopped at (the coordinates of that size were stored, as those of every size but the
 * largest). */
MV_CLONES static void gains_pass(Job *J, Py_ssize_t i0, Py_ssize_t c0, Py_ssize_t nch)
{
    const Py_ssize_t K = J->K, ng = J->ng, R1 = J->r_max + 1, grp = J->group;
    const Py_ssize_t ngp = (ng + 3) & ~(Py_ssize_t)3, row = grp * ngp;   /* padded to whole vectors */
    const Py_ssize_t ou = c0 * 4 * grp, l0 = c0 * 4;                      /* the first lane's offsets */
    double *MV_RESTRICT top = J->top + l0;
    int64_t *MV_RESTRICT at = J->topi + l0;
    Py_ssize_t level = 0, width = 0;
    for (Py_ssize_t i = i0; i < J->n; i++) {
        const Py_ssize_t r = J->size[i];
        double *MV_RESTRICT u = J->Z + i * row + ou, *MV_RESTRICT g = J->gain + i * ngp + l0;
        if (r != level) {  /* a new size: flush the last one's maxima into columns of best */
            if (level > 0) flush(J, level, top, at, l0, width);
            width = nch ? 4 * nch : J->chunks ? 4 * J->chunks[r] : ngp;
            for (Py_ssize_t j = 0; j < width; j++) { top[j] = -INFINITY; at[j] = -1; }
            level = r;
        }
        const double inv = J->invd[i], inv2 = inv * inv;
        if (r == 1) {
            const double *b = J->B + J->last[i] * J->D;
            for (Py_ssize_t j = 0; j < width; j++) {
                const Py_ssize_t L = l0 + j, gj = J->lane ? J->lane[L] : (L < ng ? L : -1);
                double s = 0.0;
                for (Py_ssize_t t = 0; t < grp; t++) {
                    const double v = gj >= 0 ? b[gj * grp + t] : 0.0;
                    u[((j >> 2) * grp + t) * 4 + (j & 3)] = v;
                    s += v * v;
                }
                const double x = inv2 * s;
                g[j] = x;
                if (x > top[j]) { top[j] = x; at[j] = i; }
            }
            continue;
        }
        const Py_ssize_t p = J->chain[i * K + r - 2];
        const double *uu = J->Z + J->uncle[i] * row + ou, *up = J->Z + p * row + ou, *gp = J->gain + p * ngp + l0;
        if (r == J->r_max) {        /* the largest size is nobody's parent or uncle: nothing stored */
            if (grp == 3) subset_pass(u, g, uu, up, gp, J->coef[i], inv2, top, at, i, width, 3, 0);
            else subset_pass(u, g, uu, up, gp, J->coef[i], inv2, top, at, i, width, 1, 0);
        } else if (grp == 3) subset_pass(u, g, uu, up, gp, J->coef[i], inv2, top, at, i, width, 3, 1);
        else subset_pass(u, g, uu, up, gp, J->coef[i], inv2, top, at, i, width, 1, 1);
    }
    if (level > 0) flush(J, level, top, at, l0, width);
    if (i0 == 0)
        for (Py_ssize_t j = 0; j < ng; j++) J->best[j * R1] = 0.0, J->arg[j * R1] = -1;
}

static void gains(Job *J)
{
    coefficients(J);
    gains_pass(J, 0, 0, 0);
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
        double *MV_RESTRICT nv = J->nval;
        const double *MV_RESTRICT vv = J->val;
        /* the first j + 1 groups reach at most (j + 1) r_max: beyond, every value stays -inf and
         * the traceback never goes (a fifth of the table at 18 joints) */
        const Py_ssize_t hi = (j + 1) * (R1 - 1) < budget ? (j + 1) * (R1 - 1) : budget;
        for (Py_ssize_t b = 0; b <= hi; b++) { nv[b] = -INFINITY; cj[b] = 0; }
        /* r outside, so the inner loop runs along the budget and vectorises; r ascending with a
         * strict comparison keeps the smaller count on ties, as before */
        for (Py_ssize_t r = 0; r < R1 && r <= hi; r++) {
            const double gr = gj[r];
            for (Py_ssize_t b = r; b <= hi; b++) {
                const double v = vv[b - r] + gr;
                const int better = v > nv[b];
                nv[b] = better ? v : nv[b];
                cj[b] = better ? (int64_t)r : cj[b];
            }
        }
        memcpy(J->val, J->nval, (size_t)(hi + 1) * sizeof(double));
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
                if (a == b) Lc[a * 16 + a] = sqrt(max_floor(v, TINY * J->ridge));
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

static PyObject *step(PyObject *Py_UNUSED(self), PyObject *args)
{
    Py_buffer G, B, size, last, chain, uncle, grand, Z, L, invd, gain, best, arg, val, nval, choice, alloc, C, schur,
        top, topi;
    Job J;
    if (!PyArg_ParseTuple(args, "y*y*nnnnnny*y*y*y*y*w*w*w*w*w*w*w*w*w*w*w*dw*w*w*", &G, &B, &J.K, &J.D, &J.group,
                          &J.n_keep, &J.r_max, &J.n, &size, &last, &chain, &uncle, &grand, &Z, &L, &invd, &gain, &best,
                          &arg, &val, &nval, &choice, &alloc, &C, &J.ridge, &schur, &top, &topi))
        return NULL;
    Py_buffer *all[] = {&G, &B, &size, &last, &chain, &uncle, &grand, &Z, &L, &invd, &gain, &best, &arg, &val, &nval, &choice,
                        &alloc, &C, &schur, &top, &topi};
    if (J.K < 1 || J.K > 16 || J.group < 1 || J.D < J.group || J.D % J.group || J.r_max < 1 || J.r_max > J.K ||
        J.n < 1 || L.len < (Py_ssize_t)(2 * J.n * sizeof(double))) {
        for (size_t t = 0; t < sizeof(all) / sizeof(all[0]); t++) PyBuffer_Release(all[t]);
        PyErr_SetString(PyExc_ValueError, "_sparse.step: K must be 1..16, r_max 1..K, D a multiple of the group, L 2 n");
        return NULL;
    }
    J.ng = J.D / J.group;
    J.G = G.buf; J.B = B.buf; J.size = size.buf; J.last = last.buf; J.chain = chain.buf; J.uncle = uncle.buf;
    J.grand = grand.buf;
    J.Z = Z.buf; J.V = L.buf; J.lc = J.V + J.n; J.invd = invd.buf; J.gain = gain.buf; J.best = best.buf; J.arg = arg.buf;
    J.val = val.buf; J.nval = nval.buf; J.choice = choice.buf; J.alloc = alloc.buf; J.C = C.buf;
    J.lane = NULL; J.chunks = NULL;
    J.schur = schur.buf; J.coef = J.schur + J.n; J.top = top.buf; J.topi = topi.buf;
    Py_BEGIN_ALLOW_THREADS
    gains(&J);
    allocate(&J);
    solve(&J);
    Py_END_ALLOW_THREADS
    for (size_t t = 0; t < sizeof(all) / sizeof(all[0]); t++) PyBuffer_Release(all[t]);
    Py_RETURN_NONE;
}


/* ------------------------------------------------------------------------------------------------
 * The exact solver's iterations (decomposition._ExactRun.run) in one call.
 *
 * The weights are W = X P, so everything works on A = X^T X (D x D). One iteration: the step at
 * weights extrapolated along the last change, P + beta (P - P_prev), kept when it lowers the energy
 * (beta then grows), else the plain step at P (beta halves); the plain step not lowering the energy
 * is a fixed point. A step is: G = P^T A P, B = (A P)^T, the exact components (gains, allocate,
 * solve above), the least-squares weights P = C^T (C C^T)^-1 and the energy tr(A) - tr(C A P).
 * A P is carried along (A (P + beta dP) = A P + beta d(A P)), so A is multiplied once per step.
 *
 * Only the common case runs here. Where an iteration needs more (a component whose row of C is
 * all zero and must be revived from the residual's eigenvectors, a singular C C^T, a non-finite
 * value) the call returns before committing that iteration, with status 2, and the Python side
 * takes that one iteration its own way; the state it left is exactly that after the last
 * committed iteration.
 * ------------------------------------------------------------------------------------------------ */

typedef struct {
    const double *A;
    Py_ssize_t K, D, group, ng, n_keep, r_max, n_max;
    double tol, xx, tiny_e;
    const int64_t *ends;
    Job J;
    double *G, *Px, *APx, *Yp, *Ya, *Cn, *Pn, *APn, *CCt, *Lc;   /* Yp, Ya: live rows being solved */
    int64_t *live;
    double *ub;                   /* (ng): a bound of each group's gains (full_gains) */
    int64_t *usedg, *capg, *lane, *chunks, *upto, *wary;   /* (ng), (ng), (ngp), (K + 1), (ng), (ng) */
    int certify;                  /* 0: every group to the global cap (the plain search, for tests) */
    Py_ssize_t n_steps, n_refined;   /* component steps, and those where a bound was taken */
} Run;

/* whether a component's row of C (D entries) is all zero: an unused component */
static MV_INLINE int row_unused(const double *c, Py_ssize_t D)
{
    for (Py_ssize_t d = 0; d < D; d++) if (c[d] != 0.0) return 0;
    return 1;
}

/* decomposition._BETA0, _BETA_GROW, _BETA_MAX: the numpy iteration must take the same path */
static const double BETA0 = 0.5, BETA_GROW = 1.5, BETA_MAX = 8.0;

/* most components one group may take in the next step (decomposition._step_cap); how many each
 * group uses now into R->usedg */
static Py_ssize_t step_cap(Run *R, const double *C)
{
    Py_ssize_t most = 0;
    for (Py_ssize_t j = 0; j < R->ng; j++) {
        Py_ssize_t used = 0;
        for (Py_ssize_t k = 0; k < R->K; k++) {
            const double *c = C + k * R->D + j * R->group;
            int any = 0;
            for (Py_ssize_t t = 0; t < R->group; t++) any |= c[t] != 0.0;
            used += any;
        }
        R->usedg[j] = used;
        if (used > most) most = used;
    }
    if (R->r_max > 0) return R->r_max;
    return most + 1 < R->K ? most + 1 : R->K;
}

/* a . b over n entries, in eight interleaved partial sums: a plain loop is one chain of n
 * dependent additions, bound by their latency (G and C C^T are 155 such sums of 54 per step),
 * while these vectorise into two independent ones (3-5% off a Bandai decomposition) */
static MV_FORCE_INLINE double dot(const double *MV_RESTRICT a, const double *MV_RESTRICT b,
                                                        Py_ssize_t n)
{
    double s0[4] = {0.0, 0.0, 0.0, 0.0}, s1[4] = {0.0, 0.0, 0.0, 0.0};
    Py_ssize_t d = 0;
    for (; d + 8 <= n; d += 8)
        for (int l = 0; l < 4; l++) {
            s0[l] += a[d + l] * b[d + l];
            s1[l] += a[d + 4 + l] * b[d + 4 + l];
        }
    double s = (s0[0] + s1[0]) + (s0[1] + s1[1]) + ((s0[2] + s1[2]) + (s0[3] + s1[3]));
    for (; d < n; d++) s += a[d] * b[d];
    return s;
}

/* y -= l[0] r[0] + ... + l[m-1] r[m-1] over D entries, the terms taken in that order, so each
 * entry is the same as after m separate passes of y -= l[t] r[t] (same roundings, to the bit)
 * with one load and store of y instead of m (m <= 4) */
static MV_FORCE_INLINE void sub_rows(double *MV_RESTRICT y, const double *l,
                                                           const double *const *r, int m, Py_ssize_t D)
{
    const double *MV_RESTRICT r0 = r[0], *MV_RESTRICT r1 = r[m > 1 ? 1 : 0], *MV_RESTRICT r2 = r[m > 2 ? 2 : 0],
                 *MV_RESTRICT r3 = r[m > 3 ? 3 : 0];
    switch (m) {
    case 4: for (Py_ssize_t d = 0; d < D; d++) { double t = y[d]; t -= l[0] * r0[d]; t -= l[1] * r1[d];
                                                 t -= l[2] * r2[d]; t -= l[3] * r3[d]; y[d] = t; } break;
    case 3: for (Py_ssize_t d = 0; d < D; d++) { double t = y[d]; t -= l[0] * r0[d]; t -= l[1] * r1[d];
                                                 t -= l[2] * r2[d]; y[d] = t; } break;
    case 2: for (Py_ssize_t d = 0; d < D; d++) { double t = y[d]; t -= l[0] * r0[d]; t -= l[1] * r1[d];
                                                 y[d] = t; } break;
    default: for (Py_ssize_t d = 0; d < D; d++) y[d] -= l[0] * r0[d];
    }
}

/* rows of Y (nl x D) <- (L L^T)^-1 rows: forward then back substitution, along the rows so the
 * inner loops run over D contiguous columns, four earlier rows a pass (sub_rows) */
static MV_FORCE_INLINE void chol_solve_rows(const double *Lc, Py_ssize_t K, Py_ssize_t nl,
                                                                  double *Y, Py_ssize_t D)
{
    double l[4];
    const double *r[4];
    for (Py_ssize_t a = 0; a < nl; a++) {
        double *ya = Y + a * D;
        for (Py_ssize_t s = 0; s < a; s += 4) {
            const int m = a - s < 4 ? (int)(a - s) : 4;
            for (int t = 0; t < m; t++) l[t] = Lc[a * K + s + t], r[t] = Y + (s + t) * D;
            sub_rows(ya, l, r, m, D);
        }
        const double inv = 1.0 / Lc[a * K + a];
        for (Py_ssize_t d = 0; d < D; d++) ya[d] *= inv;
    }
    for (Py_ssize_t a = nl - 1; a >= 0; a--) {
        double *ya = Y + a * D;
        for (Py_ssize_t s = a + 1; s < nl; s += 4) {
            const int m = nl - s < 4 ? (int)(nl - s) : 4;
            for (int t = 0; t < m; t++) l[t] = Lc[(s + t) * K + a], r[t] = Y + (s + t) * D;
            sub_rows(ya, l, r, m, D);
        }
        const double inv = 1.0 / Lc[a * K + a];
        for (Py_ssize_t d = 0; d < D; d++) ya[d] *= inv;
    }
}

/* the least-squares weights of C (K x D), transposed: Pn = (C C^T)^-1 C over the rows of C with a
 * non-negligible norm, the other rows zero (decomposition._ls_weights). Where A is given also
 * APn = Pn A and tr(C A P) into *tr_out. 0, or 2 where the live block is not positive definite
 * (the caller's pseudo-inverse). CCt, Lc: (K, K); live: (K); Yp, Ya: (K, D) scratch. */
static MV_FORCE_INLINE int ls_weights(const double *C, Py_ssize_t K, Py_ssize_t D,
                                                            const double *A, double *CCt, double *Lc, int64_t *live,
                                                            double *Yp, double *Ya, double *Pn, double *APn,
                                                            double *tr_out)
{
    for (Py_ssize_t a = 0; a < K; a++)
        for (Py_ssize_t b = 0; b <= a; b++) CCt[a * K + b] = CCt[b * K + a] = dot(C + a * D, C + b * D, D);
    double dmax = 0.0;
    for (Py_ssize_t k = 0; k < K; k++) dmax = fmax(dmax, CCt[k * K + k]);
    const double floor = TINY * fmax(dmax, TINY);
    Py_ssize_t nl = 0;
    for (Py_ssize_t k = 0; k < K; k++) if (CCt[k * K + k] > floor) live[nl++] = k;
    for (Py_ssize_t a = 0; a < nl; a++)                  /* Cholesky of the live block */
        for (Py_ssize_t b = 0; b <= a; b++) {
            double v = CCt[live[a] * K + live[b]];
            for (Py_ssize_t s = 0; s < b; s++) v -= Lc[a * K + s] * Lc[b * K + s];
            if (a == b) {
                if (!(v > 0.0)) return 2;               /* not positive definite: Python's pinv */
                Lc[a * K + a] = sqrt(v);
            } else {
                Lc[a * K + b] = v / Lc[b * K + b];
            }
        }
    /* the live rows of C and of C A, packed, then both solved by the factor */
    for (Py_ssize_t a = 0; a < nl; a++) {
        const double *c = C + live[a] * D;
        memcpy(Yp + a * D, c, (size_t)D * sizeof(double));
        if (!A) continue;
        double *ya = Ya + a * D;
        for (Py_ssize_t d = 0; d < D; d++) ya[d] = 0.0;
        double l[4];
        const double *r[4];
        int m = 0;
        for (Py_ssize_t e = 0; e <= D; e++) {           /* C is sparse: skip its zeros */
            if (e < D && c[e] != 0.0) l[m] = -c[e], r[m++] = A + e * D;   /* ya += v a_e as ya -= (-v) a_e */
            if (m == 4 || (e == D && m > 0)) sub_rows(ya, l, r, m, D), m = 0;
        }
    }
    chol_solve_rows(Lc, K, nl, Yp, D);
    if (A) chol_solve_rows(Lc, K, nl, Ya, D);
    for (Py_ssize_t a = 0; a < K * D; a++) Pn[a] = 0.0;
    if (A) for (Py_ssize_t a = 0; a < K * D; a++) APn[a] = 0.0;
    double tr = 0.0;
    for (Py_ssize_t a = 0; a < nl; a++) {
        const Py_ssize_t k = live[a];
        memcpy(Pn + k * D, Yp + a * D, (size_t)D * sizeof(double));
        if (!A) continue;
        memcpy(APn + k * D, Ya + a * D, (size_t)D * sizeof(double));
        tr += dot(C + k * D, Ya + a * D, D);
    }
    if (tr_out) *tr_out = tr;
    return 0;
}

/* each group's gain with all K components, ||P_W x||^2 over its columns (W = X P), into R->ub,
 * raised by a margin: every subset's gain is a projection onto a subspace of span W, so this
 * bounds them all. 0 (no bound) where G is too ill-conditioned for that to hold to rounding: a
 * pivot of G's Cholesky factor below 1e-6 of its diagonal entry, or a component neither unused
 * (its row of G exactly zero, as its weights are) nor above the kernel's floor. Then every
 * subset's Schur complements are above the floor at which gains() drops a component, and its
 * gains are the projections to about 1e-10 (condition number below 1e6 or so). */
MV_CLONES static int full_gains(Run *R)
{
    const Py_ssize_t K = R->K, D = R->D, grp = R->group;
    const double *G = R->G, *B = R->J.B;
    double Lf[16 * 16];
    int64_t idx[16];
    double dmax = 0.0;
    for (Py_ssize_t k = 0; k < K; k++) dmax = fmax(dmax, G[k * K + k]);
    const double single_floor = TINY * fmax(dmax, TINY);
    Py_ssize_t nl = 0;
    for (Py_ssize_t k = 0; k < K; k++) {
        const double gkk = G[k * K + k];
        if (gkk == 0.0) continue;                       /* an unused component: no gain anywhere */
        if (!(gkk > single_floor)) return 0;
        double d = gkk;
        for (Py_ssize_t a = 0; a < nl; a++) {
            double v = G[k * K + idx[a]];
            for (Py_ssize_t s2 = 0; s2 < a; s2++) v -= Lf[nl * 16 + s2] * Lf[a * 16 + s2];
            v /= Lf[a * 16 + a];
            Lf[nl * 16 + a] = v;
            d -= v * v;
        }
        if (!(d > 1e-6 * gkk)) return 0;
        Lf[nl * 16 + nl] = sqrt(d);
        idx[nl++] = k;
    }
    /* the whitened rows L^-1 B[idx], all columns at once (Yp: scratch), then their squares per group */
    double *Y = R->Yp;
    for (Py_ssize_t a = 0; a < nl; a++) {
        double *ya = Y + a * D;
        memcpy(ya, B + idx[a] * D, (size_t)D * sizeof(double));
        for (Py_ssize_t s2 = 0; s2 < a; s2++) {
            const double l = Lf[a * 16 + s2], *ys = Y + s2 * D;
            for (Py_ssize_t d = 0; d < D; d++) ya[d] -= l * ys[d];
        }
        const double inv = 1.0 / Lf[a * 16 + a];
        for (Py_ssize_t d = 0; d < D; d++) ya[d] *= inv;
    }
    double most = 0.0;
    for (Py_ssize_t j = 0; j < R->ng; j++) {
        double g = 0.0;
        for (Py_ssize_t a = 0; a < nl; a++)
            for (Py_ssize_t t = 0; t < grp; t++) g += Y[a * D + j * grp + t] * Y[a * D + j * grp + t];
        if (!isfinite(g)) return 0;
        R->ub[j] = g;
        most = fmax(most, g);
    }
    for (Py_ssize_t j = 0; j < R->ng; j++) R->ub[j] = R->ub[j] * (1.0 + 1e-6) + 1e-12 * most;
    return 1;
}

/* the exact components (gains, allocate, solve) with each group's larger sizes computed only
 * where the allocation may need them.
 *
 * A group's gains are computed up to its own cap: one more component than it uses now, or two
 * for WARY_STEPS steps after the programme last took its bound (the global cap, one more than the
 * most any group uses, stays the limit). Beyond, its entries of the programme's table are the
 * bound full_gains() gives. The table is then an upper bound of the exact one, equal to it
 * wherever computed, so an optimal allocation of it that takes no group beyond what was computed
 * for it is an optimal allocation of the exact table, of the same value (and the same one: the
 * table's exact entries are the same numbers, and ties go the same way). Where one does take a
 * bound, that group's chunk is computed to the global cap (gains_pass from there) and the programme runs
 * again. The groups are ordered in the lanes by their caps, so each size computes a leading run
 * of chunks of 4 groups. Why this policy (simulated on the recorded steps, pass cost counted as
 * chunks x subsets plus the coefficients): two more for every group costs 0.69-0.84 of the plain
 * search on the Bandai walks at f = 0.3, this one 0.60-0.76; one more for every group is as
 * cheap there but takes a bound 3.4 times a step on CMU 142_08 (2.4x the plain search), where
 * the programme's last unit of budget is worth little. WARY_STEPS = 10 and 100 timed about the
 * same as 30. */
static const int64_t WARY_STEPS = 30;

static void run_components(Run *R, Py_ssize_t cap)
{
    Job *J = &R->J;
    const Py_ssize_t ng = R->ng, ngp = (ng + 3) & ~(Py_ssize_t)3, R1 = cap + 1;
    int64_t *capg = R->capg, *lane = R->lane, *chunks = R->chunks, *upto = R->upto;
    const int bound = R->certify && cap > 1 && full_gains(R);
    R->n_steps++;
    for (Py_ssize_t j = 0; j < ng; j++) {
        const Py_ssize_t c = R->usedg[j] + 1 + (R->wary[j] > 0);
        capg[j] = bound && c < cap ? c : cap;
        if (R->wary[j] > 0) R->wary[j]--;
    }
    Py_ssize_t l = 0;
    for (Py_ssize_t c = cap; c >= 0; c--)             /* by cap, descending; stable */
        for (Py_ssize_t j = 0; j < ng; j++) if (capg[j] == c) lane[l++] = j;
    for (; l < ngp; l++) lane[l] = -1;
    chunks[0] = ngp / 4;
    for (Py_ssize_t r = 1; r <= cap; r++) {
        Py_ssize_t m = 0;
        for (Py_ssize_t j = 0; j < ng; j++) m += capg[j] >= r;
        chunks[r] = (m + 3) / 4;
    }
    for (l = 0; l < ng; l++) {                         /* the largest size each lane is computed at */
        Py_ssize_t u = 0;
        for (Py_ssize_t r = 1; r <= cap; r++) if (l / 4 < chunks[r]) u = r;
        upto[lane[l]] = u;
    }
    J->lane = lane; J->chunks = chunks;
    coefficients(J);
    gains_pass(J, 0, 0, 0);
    int refined = 0;
    for (;;) {
        int relaxed = 0;
        for (Py_ssize_t j = 0; j < ng; j++) {
            double *bj = J->best + j * R1;
            for (Py_ssize_t r = upto[j] + 1; r <= cap; r++) {
                bj[r] = fmax(R->ub[j], bj[upto[j]]);
                J->arg[j * R1 + r] = -1;
                relaxed = 1;
            }
        }
        allocate(J);
        if (!relaxed) break;
        int ok = 1;
        for (Py_ssize_t c = 0; c < ngp / 4; c++) {     /* a chunk whose bound was taken: its exact sizes */
            int need = 0;
            for (l = 4 * c; l < 4 * c + 4; l++) need |= lane[l] >= 0 && J->alloc[lane[l]] > upto[lane[l]];
            if (!need) continue;
            gains_pass(J, R->ends[upto[lane[4 * c]]], c, 1);   /* its sizes above upto, exactly */
            for (l = 4 * c; l < 4 * c + 4; l++)
                if (lane[l] >= 0) upto[lane[l]] = cap, R->wary[lane[l]] = WARY_STEPS;
            ok = 0;
        }
        if (ok) break;
        if (!refined) R->n_refined++, refined = 1;
    }
    J->lane = NULL; J->chunks = NULL;
    solve(J);
}

/* one step at weights P, given transposed (K x D, as B = P^T A = (A P)^T is): Pt and APt = B.
 * Writes Cn, Pnt = (C C^T)^-1 C (the least-squares weights, transposed), APnt = (C C^T)^-1 C A and
 * the energy tr(A) - tr(C A P). 0, or 2 where Python must take the iteration. */
MV_CLONES static int run_step(Run *R, const double *Pt, const double *APt, Py_ssize_t cap, double *e_out)
{
    const Py_ssize_t K = R->K, D = R->D;
    double *G = R->G;
    for (Py_ssize_t a = 0; a < K; a++)
        for (Py_ssize_t b = 0; b < K; b++) G[a * K + b] = dot(Pt + a * D, APt + b * D, D);
    double trace = 0.0;
    for (Py_ssize_t a = 0; a < K * K; a++) if (!isfinite(G[a])) return 2;
    for (Py_ssize_t a = 0; a < K * D; a++) if (!isfinite(APt[a])) return 2;
    for (Py_ssize_t k = 0; k < K; k++) trace += G[k * K + k];
    Job *J = &R->J;
    J->G = G; J->B = APt; J->C = R->Cn;
    J->r_max = cap;
    J->n = R->ends[cap];
    J->n_keep = R->n_keep < R->ng * cap ? R->n_keep : R->ng * cap;
    J->ridge = TINY * fmax(trace / (double)K, 1.0);
    run_components(R, cap);
    double tr = 0.0;
    if (ls_weights(R->Cn, K, D, R->A, R->CCt, R->Lc, R->live, R->Yp, R->Ya, R->Pn, R->APn, &tr)) return 2;
    const double e = R->xx - tr;
    if (!isfinite(e)) return 2;
    *e_out = e > 0.0 ? e : 0.0;
    return 0;
}

static PyObject *run(PyObject *Py_UNUSED(self), PyObject *args)
{
    Py_buffer A, size, last, chain, uncle, grand, ends, C, P, AP, Pp, APp, scal, stuck, energies;
    Run R;
    memset(&R, 0, sizeof(R));
    if (!PyArg_ParseTuple(args, "y*nnnnnnddy*y*y*y*y*y*w*w*w*w*w*w*w*w*i", &A, &R.K, &R.D, &R.group, &R.n_keep,
                          &R.r_max, &R.n_max, &R.tol, &R.xx, &size, &last, &chain, &uncle, &grand, &ends, &C, &P, &AP,
                          &Pp, &APp, &scal, &stuck, &energies, &R.certify))
        return NULL;
    Py_buffer *all[] = {&A, &size, &last, &chain, &uncle, &grand, &ends, &C, &P, &AP, &Pp, &APp, &scal, &stuck, &energies};
    if (R.K < 1 || R.K > 16 || R.group < 1 || R.D < R.group || R.D % R.group) {   /* fixed-size buffers below */
        for (size_t t = 0; t < sizeof(all) / sizeof(all[0]); t++) PyBuffer_Release(all[t]);
        PyErr_SetString(PyExc_ValueError, "_sparse.run: K must be 1..16 and D a multiple of the group size");
        return NULL;
    }
    const Py_ssize_t K = R.K, D = R.D;
    R.ng = D / R.group;
    R.A = A.buf;
    R.ends = ends.buf;
    R.tiny_e = TINY * fmax(R.xx, 1.0);
    const Py_ssize_t n_all = R.ends[K], ng = R.ng, R1 = K + 1, ngp = (ng + 3) & ~(Py_ssize_t)3;
    const Py_ssize_t budget = R.n_keep < ng * K ? R.n_keep : ng * K;
    /* workspace, sized for the largest cap */
    const size_t nd = (size_t)(n_all * R.group * ngp + 2 * n_all + 3 * n_all + n_all * ngp + ng * R1 + 2 * (budget + 1) + ngp
                               + K * K + K * D + 5 * D * K + K * D + 2 * K * K + ng);
    const size_t ni = (size_t)(ng * R1 + ng * (budget + 1) + ng + ngp + K + 4 * ng + ngp + K + 1);
    double *wd = malloc(nd * sizeof(double));
    int64_t *wi = malloc(ni * sizeof(int64_t));
    if (!wd || !wi) {
        free(wd); free(wi);
        for (size_t t = 0; t < sizeof(all) / sizeof(all[0]); t++) PyBuffer_Release(all[t]);
        return PyErr_NoMemory();
    }
    Job *J = &R.J;
    double *q = wd;
    int64_t *qi = wi;
    J->K = K; J->D = D; J->group = R.group; J->ng = ng;
    J->size = size.buf; J->last = last.buf; J->chain = chain.buf; J->uncle = uncle.buf;  J->grand = grand.buf;
    J->Z = q; q += n_all * R.group * ngp;  J->V = q; q += n_all;  J->lc = q; q += n_all;  J->invd = q; q += n_all;  J->schur = q; q += n_all;  J->coef = q; q += n_all;
    J->gain = q; q += n_all * ngp;  J->best = q; q += ng * R1;  J->val = q; q += budget + 1;
    J->nval = q; q += budget + 1;  J->top = q; q += ngp;
    R.G = q; q += K * K;  R.Yp = q; q += K * D;  R.Px = q; q += D * K;  R.APx = q; q += D * K;
    R.Pn = q; q += D * K;  R.APn = q; q += D * K;  R.Ya = q; q += D * K;  R.Cn = q; q += K * D;
    R.CCt = q; q += K * K;  R.Lc = q; q += K * K;  R.ub = q; q += ng;
    J->arg = qi; qi += ng * R1;  J->choice = qi; qi += ng * (budget + 1);  J->alloc = qi; qi += ng;
    J->topi = qi; qi += ngp;  R.live = qi; qi += K;
    R.usedg = qi; qi += ng;  R.capg = qi; qi += ng;  R.upto = qi; qi += ng;  R.lane = qi; qi += ngp;
    R.chunks = qi; qi += K + 1;  R.wary = qi; qi += ng;
    for (Py_ssize_t j = 0; j < ng; j++) R.wary[j] = 0;
    J->lane = NULL; J->chunks = NULL;

    double *Cs = C.buf, *Ps = P.buf, *APs = AP.buf, *Pps = Pp.buf, *APps = APp.buf, *sc = scal.buf, *en = energies.buf;
    int64_t *st = stuck.buf;        /* st[0]: 1 when a stuck mask is set; st[1..K]: the mask */
    double e = sc[0], beta = sc[1];
    int has_prev = sc[2] != 0.0;
    Py_ssize_t done = 0;
    int status = 0;                  /* 0: n_max iterations, 1: converged, 2: Python's turn */
    const Py_ssize_t DK = D * K, KD = K * D;
    Py_BEGIN_ALLOW_THREADS
    while (done < R.n_max) {
        const Py_ssize_t cap = step_cap(&R, Cs);
        double bnew = beta, en_new = 0.0;
        int accepted = 0;
        if (has_prev && beta > 0.0) {
            for (Py_ssize_t a = 0; a < DK; a++) {
                R.Px[a] = Ps[a] + beta * (Ps[a] - Pps[a]);
                R.APx[a] = APs[a] + beta * (APs[a] - APps[a]);
            }
            if (run_step(&R, R.Px, R.APx, cap, &en_new)) { status = 2; break; }
            if (en_new < e) {
                accepted = 1;
                bnew = beta * BETA_GROW < BETA_MAX ? beta * BETA_GROW : BETA_MAX;
            } else {
                bnew = beta > 0.05 ? beta / 2 : 0.0;
            }
        }
        if (!accepted) {
            int anydead = 0, same = st[0] != 0;
            for (Py_ssize_t k = 0; k < K; k++) {
                const int dk = row_unused(Cs + k * D, D);
                anydead |= dk;
                if (st[0] && st[1 + k] != dk) same = 0;
            }
            if (anydead && !same) { status = 2; break; }   /* a revival: Python's eigenvectors */
            if (run_step(&R, Ps, APs, cap, &en_new)) { status = 2; break; }
            /* a component the step leaves unused even at the residual's direction stays unused */
            if (anydead)
                for (Py_ssize_t k = 0; k < K; k++) st[1 + k] = row_unused(R.Cn + k * D, D);
            st[0] = anydead;
            if (en_new >= e) { beta = bnew; status = 1; break; }   /* a fixed point */
            if (bnew == 0.0) bnew = BETA0 / 5;
        }
        const double e_old = e;
        memcpy(Pps, Ps, (size_t)DK * sizeof(double));
        memcpy(APps, APs, (size_t)DK * sizeof(double));
        memcpy(Ps, R.Pn, (size_t)DK * sizeof(double));
        memcpy(APs, R.APn, (size_t)DK * sizeof(double));
        memcpy(Cs, R.Cn, (size_t)KD * sizeof(double));
        e = en_new;
        beta = bnew;
        has_prev = 1;
        en[done++] = e;
        if (e_old <= R.tiny_e || e_old - e <= R.tol * e_old) { status = 1; break; }
    }
    Py_END_ALLOW_THREADS
    sc[0] = e; sc[1] = beta; sc[2] = has_prev;
    free(wd); free(wi);
    for (size_t t = 0; t < sizeof(all) / sizeof(all[0]); t++) PyBuffer_Release(all[t]);
    return Py_BuildValue("ninn", done, status, R.n_steps, R.n_refined);
}


/* ------------------------------------------------------------------------------------------------
 * The greedy initialisation (decomposition._greedy_init), K components on the residual.
 *
 * Each one starts at the joint of largest residual energy. Its weight curve is the leading
 * left singular vector of that joint's (F, 3) residual block times its singular value, taken as
 * R v for the leading eigenvector v of the 3 x 3 Gram matrix R^T R (cyclic Jacobi), with the sign
 * that makes its largest-magnitude entry positive (numpy's path applies the same rule to its SVD:
 * an SVD's sign depends on the LAPACK build). The residual is never formed: joint energies are
 * kept per column and updated by each new component, the block comes from X and the components so
 * far, and w^T R from w^T X (as the numpy path). Numpy takes 0.6-1 ms per initialisation here,
 * mostly in the call overhead of 10 small operations per component; a decomposition makes two.
 * ------------------------------------------------------------------------------------------------ */

/* leading eigenvector of a symmetric 3 x 3 matrix (row-major, overwritten) into v */
static void eig3_top(double *M, double *v)
{
    double V[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    for (int sweep = 0; sweep < 50; sweep++) {
        const double off = M[1] * M[1] + M[2] * M[2] + M[5] * M[5];
        const double diag = M[0] * M[0] + M[4] * M[4] + M[8] * M[8];
        if (off <= 1e-36 * diag || off == 0.0) break;
        for (int p = 0; p < 2; p++)
            for (int q = p + 1; q < 3; q++) {
                const double apq = M[p * 3 + q];
                if (apq == 0.0) continue;
                const double app = M[p * 3 + p], aqq = M[q * 3 + q];
                const double theta = (aqq - app) / (2.0 * apq);
                const double t = (theta >= 0 ? 1.0 : -1.0) / (fabs(theta) + sqrt(theta * theta + 1.0));
                const double c = 1.0 / sqrt(t * t + 1.0), sn = t * c;
                for (int k = 0; k < 3; k++) {        /* M <- J^T M J, columns then rows */
                    const double mkp = M[k * 3 + p], mkq = M[k * 3 + q];
                    M[k * 3 + p] = c * mkp - sn * mkq;
                    M[k * 3 + q] = sn * mkp + c * mkq;
                }
                for (int k = 0; k < 3; k++) {
                    const double mpk = M[p * 3 + k], mqk = M[q * 3 + k];
                    M[p * 3 + k] = c * mpk - sn * mqk;
                    M[q * 3 + k] = sn * mpk + c * mqk;
                }
                for (int k = 0; k < 3; k++) {
                    const double vkp = V[k * 3 + p], vkq = V[k * 3 + q];
                    V[k * 3 + p] = c * vkp - sn * vkq;
                    V[k * 3 + q] = sn * vkp + c * vkq;
                }
            }
    }
    int top = 0;
    for (int k = 1; k < 3; k++) if (M[k * 4] > M[top * 4]) top = k;
    for (int k = 0; k < 3; k++) v[k] = V[k * 3 + top];
}

/* keep the `keep` largest scores' groups of c (n groups of `grp` entries), zero the rest; ties to
 * the lower index. score, kept: scratch (n) */
static void keep_top(double *c, Py_ssize_t n, Py_ssize_t grp, Py_ssize_t keep, double *score, int64_t *kept)
{
    if (keep >= n) return;
    for (Py_ssize_t j = 0; j < n; j++) {
        double e = 0.0;
        for (Py_ssize_t t = 0; t < grp; t++) e += c[j * grp + t] * c[j * grp + t];
        score[j] = e;
        kept[j] = 0;
    }
    for (Py_ssize_t m = 0; m < keep; m++) {   /* keep is a few joints: selection, not a sort */
        Py_ssize_t best = -1;
        for (Py_ssize_t j = 0; j < n; j++)
            if (!kept[j] && (best < 0 || score[j] > score[best])) best = j;
        if (best < 0 || !(score[best] > 0.0)) break;
        kept[best] = 1;
    }
    for (Py_ssize_t j = 0; j < n; j++)
        if (!kept[j]) for (Py_ssize_t t = 0; t < grp; t++) c[j * grp + t] = 0.0;
}

static PyObject *greedy(PyObject *Py_UNUSED(self), PyObject *args)
{
    Py_buffer Xb, Wb, Cb;
    Py_ssize_t F, D, K, keep;
    int group, nonneg;
    if (!PyArg_ParseTuple(args, "y*nnnniiw*w*", &Xb, &F, &D, &K, &keep, &group, &nonneg, &Wb, &Cb))
        return NULL;
    if (F < 1 || D < 3 || D % 3 || K < 1 || (group != 1 && group != 3) || keep < 0 ||
        Xb.len < (Py_ssize_t)(F * D * sizeof(double)) || Wb.len < (Py_ssize_t)(F * K * sizeof(double)) ||
        Cb.len < (Py_ssize_t)(K * D * sizeof(double))) {
        PyBuffer_Release(&Xb); PyBuffer_Release(&Wb); PyBuffer_Release(&Cb);
        PyErr_SetString(PyExc_ValueError, "_sparse.greedy: bad shapes");
        return NULL;
    }
    const double *X = Xb.buf;
    double *W = Wb.buf, *C = Cb.buf;      /* (F, K), (K, D): zero on entry */
    const Py_ssize_t N = D / 3, ng = D / group;
    double *col = malloc((size_t)D * sizeof(double)), *R = malloc((size_t)F * 3 * sizeof(double));
    double *w = malloc((size_t)F * sizeof(double)), *g = malloc((size_t)D * sizeof(double));
    double *score = malloc((size_t)ng * sizeof(double)), *wW = malloc((size_t)K * sizeof(double));
    int64_t *kept = malloc((size_t)ng * sizeof(int64_t));
    if (!col || !R || !w || !g || !score || !wW || !kept) {
        free(col); free(R); free(w); free(g); free(score); free(wW); free(kept);
        PyBuffer_Release(&Xb); PyBuffer_Release(&Wb); PyBuffer_Release(&Cb);
        return PyErr_NoMemory();
    }
    Py_ssize_t made = 0;
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t d = 0; d < D; d++) col[d] = 0.0;
    for (Py_ssize_t f = 0; f < F; f++)
        for (Py_ssize_t d = 0; d < D; d++) col[d] += X[f * D + d] * X[f * D + d];
    double xx = 0.0;
    for (Py_ssize_t d = 0; d < D; d++) xx += col[d];
    for (Py_ssize_t k = 0; k < K; k++) {
        Py_ssize_t j = 0;
        double ej = -1.0;
        for (Py_ssize_t q = 0; q < N; q++) {
            const double e = col[3 * q] + col[3 * q + 1] + col[3 * q + 2];
            if (e > ej) ej = e, j = q;
        }
        if (ej <= TINY * fmax(xx, 1.0)) break;       /* the residual is exhausted */
        double M[9] = {0.0};
        for (Py_ssize_t f = 0; f < F; f++) {
            double r[3];
            for (int t = 0; t < 3; t++) {
                double v = X[f * D + 3 * j + t];
                for (Py_ssize_t m = 0; m < k; m++) v -= W[f * K + m] * C[m * D + 3 * j + t];
                r[t] = v;
                R[f * 3 + t] = v;
            }
            for (int a = 0; a < 3; a++)
                for (int b = 0; b < 3; b++) M[a * 3 + b] += r[a] * r[b];
        }
        double v[3];
        eig3_top(M, v);
        double big = 0.0;
        Py_ssize_t at = 0;
        for (Py_ssize_t f = 0; f < F; f++) {
            w[f] = R[f * 3] * v[0] + R[f * 3 + 1] * v[1] + R[f * 3 + 2] * v[2];
            if (fabs(w[f]) > big) big = fabs(w[f]), at = f;
        }
        const double sign = w[at] < 0.0 ? -1.0 : 1.0;
        double scale = 0.0;                        /* the projection P_v: w / max|w|, or max(0, w) / max w */
        for (Py_ssize_t f = 0; f < F; f++) {
            w[f] *= sign;
            if (nonneg && w[f] < 0.0) w[f] = 0.0;
            if (fabs(w[f]) > scale) scale = fabs(w[f]);
        }
        if (!(scale > TINY)) break;
        double ww = 0.0;
        for (Py_ssize_t f = 0; f < F; f++) w[f] /= scale, ww += w[f] * w[f];
        for (Py_ssize_t m = 0; m < k; m++) wW[m] = 0.0;
        for (Py_ssize_t d = 0; d < D; d++) g[d] = 0.0;
        for (Py_ssize_t f = 0; f < F; f++) {
            const double wf = w[f];
            for (Py_ssize_t m = 0; m < k; m++) wW[m] += wf * W[f * K + m];
            for (Py_ssize_t d = 0; d < D; d++) g[d] += wf * X[f * D + d];
        }
        for (Py_ssize_t m = 0; m < k; m++)
            for (Py_ssize_t d = 0; d < D; d++) g[d] -= wW[m] * C[m * D + d];
        double *c = C + k * D;
        for (Py_ssize_t d = 0; d < D; d++) c[d] = g[d] / ww;
        if (keep > 0) keep_top(c, ng, group, keep, score, kept);
        for (Py_ssize_t f = 0; f < F; f++) W[f * K + k] = w[f];
        /* ||R_d - w c_d||^2 = ||R_d||^2 - 2 c_d w^T R_d + c_d^2 w^T w */
        for (Py_ssize_t d = 0; d < D; d++) col[d] -= c[d] * (2.0 * g[d] - ww * c[d]);
        made = k + 1;
    }
    Py_END_ALLOW_THREADS
    free(col); free(R); free(w); free(g); free(score); free(wW); free(kept);
    PyBuffer_Release(&Xb); PyBuffer_Release(&Wb); PyBuffer_Release(&Cb);
    return PyLong_FromSsize_t(made);
}


/* decomposition._ls_weights for the iterations the compiled loop hands back, with the loop's own
 * arithmetic (the numpy version loops over rows in Python: 0.1 ms a call, five calls in a
 * decomposition at f = 0.1) */
MV_CLONES static int lsq_impl(const double *C, Py_ssize_t K, Py_ssize_t D, double *Pt, double *work, int64_t *live)
{
    double *CCt = work, *Lc = work + K * K, *Yp = work + 2 * K * K;
    return ls_weights(C, K, D, NULL, CCt, Lc, live, Yp, NULL, Pt, NULL, NULL);
}

static PyObject *lsq(PyObject *Py_UNUSED(self), PyObject *args)
{
    Py_buffer Cb, Pb;
    Py_ssize_t K, D;
    if (!PyArg_ParseTuple(args, "y*nnw*", &Cb, &K, &D, &Pb)) return NULL;
    if (K < 1 || K > 16 || D < 1 || Cb.len < (Py_ssize_t)(K * D * sizeof(double)) ||
        Pb.len < (Py_ssize_t)(K * D * sizeof(double))) {
        PyBuffer_Release(&Cb); PyBuffer_Release(&Pb);
        PyErr_SetString(PyExc_ValueError, "_sparse.lsq: K must be 1..16, buffers (K, D)");
        return NULL;
    }
    double *work = malloc((size_t)(2 * K * K + K * D) * sizeof(double));
    int64_t live[16];
    if (!work) {
        PyBuffer_Release(&Cb); PyBuffer_Release(&Pb);
        return PyErr_NoMemory();
    }
    int status;
    Py_BEGIN_ALLOW_THREADS
    status = lsq_impl(Cb.buf, K, D, Pb.buf, work, live);
    Py_END_ALLOW_THREADS
    free(work);
    PyBuffer_Release(&Cb); PyBuffer_Release(&Pb);
    return PyBool_FromLong(status == 0);
}

static PyMethodDef methods[] = {
    {"step", step, METH_VARARGS, "Exact sparse component step (see motionviewer.core.decomposition)."},
    {"run", run, METH_VARARGS, "Iterations of the exact solver (see decomposition._ExactRun)."},
    {"greedy", greedy, METH_VARARGS, "The greedy initialisation (see decomposition._greedy_init)."},
    {"lsq", lsq, METH_VARARGS, "Least-squares weights of the components (see decomposition._ls_weights)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_sparse", NULL, -1, methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__sparse(void) { return PyModule_Create(&module); }
