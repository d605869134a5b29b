/* The brute-force k nearest neighbours of the fast path, compiled: the one implementation of
 * pssim.fast.knn._knn_brute_all (the numba loops call it by name, pssim/fast/cknn.py).
 *
 * The sets are pssim.model.knn_indices': the k nearest *other* agents by squared distance
 * dx*dx + dy*dy, ties to the lower index, each set in ascending index. With a previous set the
 * largest current distance to it bounds the k-th distance from above (exact): when exactly k
 * others lie within the bound the set is unchanged; otherwise the candidates within it are
 * ranked. Ranks count strictly closer candidates; exactly k with rank < k means no tie straddles
 * the k-th distance; otherwise candidates are ranked by (distance, index). Above RANK_MAX
 * candidates (the first step, or a forced brute force at large N) an insertion selection.
 *
 * Two instruction sets, chosen at run time, give the same sets bit for bit (same arithmetic;
 * built with -ffp-contract=off): a portable one, and on x86-64 with AVX2 one that packs the
 * candidates 4 at a time (movemask and a permutation table) and counts ranks in registers, 16
 * candidates per block, without horizontal sums. docs/speed.md records why (measured).
 *
 * Not a Python module in use: PyInit__cknn only lets setuptools build it as an extension.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>
#define PSSIM_X86 1
#else
#define PSSIM_X86 0
#endif

#define RANK_MAX 48

/* the interface's version: pssim/fast/cknn.py refuses a library built from another one (a stale
 * in-place build after a pull), raise it with any change to an exported signature or meaning */
int64_t pssim_knn_version(void) { return 1; }

/* workspace (doubles) needed at n agents and k neighbours: row, cd, ci, rk (n + 16 each), bd, bi */
int64_t pssim_knn_ws_size(int64_t n, int64_t k) { return 4 * (n + 16) + 2 * k + 8; }

/* the workspace's parts (pssim_knn_ws_size): row, cd, ci, rk of n + 16 each, then bd, bi of k */
static inline void split_ws(double *ws, int64_t n, int k, double **row, double **cd, int64_t **ci, int64_t **rk,
                            double **bd, int64_t **bi)
{
    *row = ws;
    *cd = ws + (n + 16);
    *ci = (int64_t *)(ws + 2 * (n + 16));
    *rk = (int64_t *)(ws + 3 * (n + 16));
    *bd = ws + 4 * (n + 16);
    *bi = (int64_t *)(*bd + k);
}

/* -1 undecided, 0 portable, 1 AVX2 */
static int isa = -1;

int64_t pssim_knn_isa(int64_t want)
{
    /* want: -1 the best this CPU has, 0 portable, 1 AVX2 (refused without it); returns the ISA in use */
    int have_avx2 = 0;
#if PSSIM_X86
    __builtin_cpu_init();
    have_avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("popcnt");
#endif
    if (want == 0 || (want == 1 && !have_avx2)) isa = 0;
    else isa = have_avx2;
    return isa;
}

/* The k smallest of cnt candidates (distances cd, indices ci in ascending index order) into nb,
 * ascending index, given the ranks rk[q] = #{q2 : cd[q2] < cd[q]} (cnt <= RANK_MAX). */
static inline void keep_ranked(int k, int cnt, const double *cd, const int64_t *ci, const int64_t *rk,
                               int64_t *nb)
{
    int nk = 0;
    for (int q = 0; q < cnt; q++) nk += rk[q] < k;
    int w = 0;
    if (nk == k) {
        for (int q = 0; q < cnt; q++) {
            nb[w] = ci[q];
            w += rk[q] < k;
            if (w == k) break;
        }
        return;
    }
    /* a tie at the k-th distance (rare): rank by (distance, index), lower index first */
    for (int q = 0; q < cnt && w < k; q++) {
        double d = cd[q];
        int r = 0;
        for (int q2 = 0; q2 < cnt; q2++) r += (cd[q2] < d) | ((cd[q2] == d) & (q2 < q));
        if (r < k) nb[w++] = ci[q];
    }
    for (; w < k; w++) nb[w] = 0; /* fewer than k candidates: only with NaN positions */
}

/* insertion selection over many candidates (in ascending index), then the indices sorted */
static void keep_inserted(int64_t n, int k, int cnt, const double *cd, const int64_t *ci, double *bd, int64_t *bi,
                          int64_t *nb)
{
    for (int s = 0; s < k; s++) { bd[s] = INFINITY; bi[s] = n; }
    for (int c = 0; c < cnt; c++) {
        double d = cd[c];
        if (d < bd[k - 1]) {
            int s = k - 1;
            while (s > 0 && d < bd[s - 1]) { bd[s] = bd[s - 1]; bi[s] = bi[s - 1]; s--; }
            bd[s] = d;
            bi[s] = ci[c];
        }
    }
    for (int s = 1; s < k; s++) {
        int64_t v = bi[s];
        int t = s;
        while (t > 0 && bi[t - 1] > v) { bi[t] = bi[t - 1]; t--; }
        bi[t] = v;
    }
    for (int s = 0; s < k; s++) nb[s] = bi[s] < n ? bi[s] : 0; /* < k candidates only with NaN positions */
}

/* the bound from last step's set: the largest current squared distance to it */
static inline double prev_bound(int k, const double *px, const double *py, const int64_t *nb, double xi, double yi)
{
    double thr = 0.0;
    for (int s = 0; s < k; s++) {
        int64_t j = nb[s];
        double dx = px[j] - xi, dy = py[j] - yi;
        double v = dx * dx + dy * dy;
        thr = v > thr ? v : thr;
    }
    return thr;
}

/* squared distances from (xi, yi) to agents j0..n-1 into row; returns cnt plus how many are <= thr */
static inline int distances_counted(int64_t j0, int64_t n, const double *px, const double *py, double xi, double yi,
                                    double thr, double *row, int cnt)
{
    for (int64_t j = j0; j < n; j++) {
        double dx = px[j] - xi, dy = py[j] - yi;
        double v = dx * dx + dy * dy;
        row[j] = v;
        cnt += v <= thr;
    }
    return cnt;
}

static void knn_portable(int64_t n, int k, const double *px, const double *py, int64_t *nbrs, int have_prev,
                         double *ws, double *nd2, int want_d2)
{
    double *row, *cd, *bd;
    int64_t *ci, *rk, *bi;
    split_ws(ws, n, k, &row, &cd, &ci, &rk, &bd, &bi);
    for (int64_t i = 0; i < n; i++) {
        int64_t *nb = nbrs + i * k;
        const double xi = px[i], yi = py[i];
        const double thr = have_prev ? prev_bound(k, px, py, nb, xi, yi) : INFINITY;
        int cnt = distances_counted(0, n, px, py, xi, yi, thr, row, 0);
        cnt -= row[i] <= thr; /* the agent itself */
        row[i] = INFINITY;
        if (!(have_prev && cnt == k)) {
            cnt = 0;
            for (int64_t j = 0; j < n; j++) {
                double v = row[j];
                ci[cnt] = j;
                cd[cnt] = v;
                cnt += (v <= thr) & (j != i);
            }
            if (cnt <= RANK_MAX) {
                /* rk[q] = #{q2 : cd[q2] < cd[q]}, counted over the candidates padded with +inf to
                 * a multiple of 8 (a fixed-width reduction the compiler vectorises) */
                const int c8 = (cnt + 7) & ~7;
                for (int q = cnt; q < c8; q++) cd[q] = INFINITY;
                for (int q = 0; q < cnt; q++) {
                    const double d = cd[q];
                    int64_t r = 0;
                    for (int q2 = 0; q2 < c8; q2++) r += cd[q2] < d;
                    rk[q] = r;
                }
                keep_ranked(k, cnt, cd, ci, rk, nb);
            } else {
                keep_inserted(n, k, cnt, cd, ci, bd, bi, nb);
            }
        }
        if (want_d2)
            for (int s = 0; s < k; s++) nd2[i * k + s] = row[nb[s]];
    }
}

#if PSSIM_X86
/* for each 4-lane mask, the 32-bit lane pairs that move its kept 64-bit lanes to the front */
static const int32_t PACK_LUT[16][8] __attribute__((aligned(32))) = {
    {0, 1, 0, 1, 0, 1, 0, 1},
    {0, 1, 0, 1, 0, 1, 0, 1},
    {2, 3, 0, 1, 0, 1, 0, 1},
    {0, 1, 2, 3, 0, 1, 0, 1},
    {4, 5, 0, 1, 0, 1, 0, 1},
    {0, 1, 4, 5, 0, 1, 0, 1},
    {2, 3, 4, 5, 0, 1, 0, 1},
    {0, 1, 2, 3, 4, 5, 0, 1},
    {6, 7, 0, 1, 0, 1, 0, 1},
    {0, 1, 6, 7, 0, 1, 0, 1},
    {2, 3, 6, 7, 0, 1, 0, 1},
    {0, 1, 2, 3, 6, 7, 0, 1},
    {4, 5, 6, 7, 0, 1, 0, 1},
    {0, 1, 4, 5, 6, 7, 0, 1},
    {2, 3, 4, 5, 6, 7, 0, 1},
    {0, 1, 2, 3, 4, 5, 6, 7},
};

__attribute__((target("avx2,popcnt"))) static void knn_avx2(int64_t n, int k, const double *px, const double *py,
                                                     int64_t *nbrs, int have_prev, double *ws, double *nd2,
                                                     int want_d2)
{
    double *row, *cd, *bd;
    int64_t *ci, *rk, *bi;
    split_ws(ws, n, k, &row, &cd, &ci, &rk, &bd, &bi);
    const int64_t n4 = (n + 3) & ~(int64_t)3;
    for (int64_t j = n; j < n4; j++) row[j] = INFINITY; /* padding: never a candidate */
    for (int64_t i = 0; i < n; i++) {
        int64_t *nb = nbrs + i * k;
        const double xi = px[i], yi = py[i];
        const double thr = have_prev ? prev_bound(k, px, py, nb, xi, yi) : INFINITY;
        const __m256d vx = _mm256_set1_pd(xi), vy = _mm256_set1_pd(yi), vt = _mm256_set1_pd(thr);
        __m256i vcnt = _mm256_setzero_si256();
        int64_t j = 0;
#pragma GCC unroll 4
        for (; j + 4 <= n; j += 4) {
            __m256d dx = _mm256_sub_pd(_mm256_loadu_pd(px + j), vx);
            __m256d dy = _mm256_sub_pd(_mm256_loadu_pd(py + j), vy);
            __m256d d = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy));
            _mm256_storeu_pd(row + j, d);
            vcnt = _mm256_sub_epi64(vcnt, _mm256_castpd_si256(_mm256_cmp_pd(d, vt, _CMP_LE_OQ)));
        }
        int64_t cc[4];
        _mm256_storeu_si256((__m256i *)cc, vcnt);
        int cnt = distances_counted(j, n, px, py, xi, yi, thr, row, (int)(cc[0] + cc[1] + cc[2] + cc[3]));
        cnt -= row[i] <= thr; /* the agent itself */
        row[i] = INFINITY;
        if (!(have_prev && cnt == k)) {
            /* left-pack the candidates (d <= thr, not i) in ascending index */
            cnt = 0;
            __m256i jv = _mm256_set_epi64x(3, 2, 1, 0);
            const __m256i four = _mm256_set1_epi64x(4);
            for (j = 0; j < n4; j += 4) {
                __m256d d = _mm256_loadu_pd(row + j);
                int msk = _mm256_movemask_pd(_mm256_cmp_pd(d, vt, _CMP_LE_OQ));
                if (i >= j && i < j + 4) msk &= ~(1 << (i - j));
                if (j + 4 > n) msk &= (1 << (n - j)) - 1; /* padding lanes (d = inf <= thr = inf) */
                __m256i p = _mm256_load_si256((const __m256i *)PACK_LUT[msk]);
                _mm256_storeu_pd(cd + cnt, _mm256_castps_pd(_mm256_permutevar8x32_ps(_mm256_castpd_ps(d), p)));
                _mm256_storeu_si256((__m256i *)(ci + cnt), _mm256_permutevar8x32_epi32(jv, p));
                cnt += __builtin_popcount(msk);
                jv = _mm256_add_epi64(jv, four);
            }
            if (cnt <= RANK_MAX) {
                /* rk[q] = #{q2 : cd[q2] < cd[q]}: 16 candidates per block in registers */
                const int c16 = (cnt + 15) & ~15;
                for (int q = cnt; q < c16; q++) cd[q] = INFINITY;
                for (int g = 0; g < c16; g += 16) {
                    const __m256d c0 = _mm256_loadu_pd(cd + g), c1 = _mm256_loadu_pd(cd + g + 4);
                    const __m256d c2 = _mm256_loadu_pd(cd + g + 8), c3 = _mm256_loadu_pd(cd + g + 12);
                    __m256i r0 = _mm256_setzero_si256(), r1 = r0, r2 = r0, r3 = r0;
                    for (int q2 = 0; q2 < cnt; q2++) {
                        const __m256d b = _mm256_broadcast_sd(cd + q2);
                        r0 = _mm256_sub_epi64(r0, _mm256_castpd_si256(_mm256_cmp_pd(b, c0, _CMP_LT_OQ)));
                        r1 = _mm256_sub_epi64(r1, _mm256_castpd_si256(_mm256_cmp_pd(b, c1, _CMP_LT_OQ)));
                        r2 = _mm256_sub_epi64(r2, _mm256_castpd_si256(_mm256_cmp_pd(b, c2, _CMP_LT_OQ)));
                        r3 = _mm256_sub_epi64(r3, _mm256_castpd_si256(_mm256_cmp_pd(b, c3, _CMP_LT_OQ)));
                    }
                    _mm256_storeu_si256((__m256i *)(rk + g), r0);
                    _mm256_storeu_si256((__m256i *)(rk + g + 4), r1);
                    _mm256_storeu_si256((__m256i *)(rk + g + 8), r2);
                    _mm256_storeu_si256((__m256i *)(rk + g + 12), r3);
                }
                keep_ranked(k, cnt, cd, ci, rk, nb);
            } else {
                keep_inserted(n, k, cnt, cd, ci, bd, bi, nb);
            }
        }
        if (want_d2)
            for (int s = 0; s < k; s++) nd2[i * k + s] = row[nb[s]];
    }
}
#endif

/* Every agent's k nearest others into nbrs (n, k) (ascending index); with have_prev its rows
 * hold last step's sets. ws: pssim_knn_ws_size(n, k) doubles. With want_d2 each neighbour's
 * squared distance into nd2 (n, k). */
void pssim_knn_brute(int64_t n, int64_t k, const double *px, const double *py, int64_t *nbrs, int64_t have_prev,
                     double *ws, double *nd2, int64_t want_d2)
{
    if (isa < 0) pssim_knn_isa(-1);
#if PSSIM_X86
    if (isa == 1) {
        knn_avx2(n, (int)k, px, py, nbrs, have_prev != 0, ws, nd2, want_d2 != 0);
        return;
    }
#endif
    knn_portable(n, (int)k, px, py, nbrs, have_prev != 0, ws, nd2, want_d2 != 0);
}

static struct PyModuleDef cknn_module = {PyModuleDef_HEAD_INIT, "_cknn",
                                         "pssim's compiled kNN (loaded by pssim.fast.cknn, not imported).", -1, NULL};

PyMODINIT_FUNC PyInit__cknn(void) { return PyModule_Create(&cknn_module); }
