/* The fast path's compiled parts, each the one implementation of its equation (the numba loops call
 * them by name, pssim/fast/cknn.py): the brute-force k nearest neighbours (pssim.fast.knn.knn_brute_all,
 * most of this file), then the H update (pssim.fast.step.h_update), the training rewards
 * (pssim.fast.step.reward_all) and the exact percept, action draw, counts, turn and move
 * (pssim.fast.step.percept_all, bin_states, pick_all, act_all_raw).
 *
 * The kNN.
 * The sets are pssim.model.knn_indices': the k nearest *other* agents by squared distance
 * dx*dx + dy*dy, ties to the lower index, each set in ascending index. With a previous set the
 * largest current distance to it bounds the k-th distance from above (exact): when exactly k
 * others lie within the bound the set is unchanged; otherwise the candidates within it are
 * ranked. Ranks count strictly closer candidates; exactly k with rank < k means no tie straddles
 * the k-th distance; otherwise candidates are ranked by (distance, index). Above RANK_MAX
 * candidates (the first step, or a forced brute force at large N) an insertion selection.
 *
 * Three paths, chosen at run time, give the same sets bit for bit (same arithmetic; built with
 * -ffp-contract=off):
 *  - portable (any CPU): the bound and the ranks above, in plain C;
 *  - "avx2-rank" (x86-64 with AVX2): the same algorithm, the candidates packed 4 at a time
 *    (movemask and a permutation table) and ranked in registers, 16 candidates per block;
 *  - "avx2" (the default on AVX2, k <= VK_MAX): SIMD across agents, no previous set used. Four
 *    query agents share a register, one per lane. Pass 1 scans every j once: the squared
 *    distance of j to the 4 agents (the agent itself NaN, never kept), kept in a scratch row,
 *    and each lane's k smallest distances in k sorted registers by a branch-free insertion,
 *    B_s = min(max(B_(s-1), d), B_s) (operand order: a NaN d leaves every B_s unchanged). B_(k-1)
 *    is the k-th smallest distance v. Pass 2 sets bit j of a lane's mask when d_j <= v, so the
 *    set comes out in ascending index by counting trailing zeros. Exactly k bits: that is the
 *    set. More (a tie at v): every j with d_j < v (there are #{s : B_s < v} of them) and the
 *    lowest-index ones with d_j == v, the model's rule. Fewer: only with NaN positions.
 *    With a previous set, the group first counts the others within each lane's bound (one pass
 *    that also keeps the distances): lanes with exactly k keep their set; a lone changed lane
 *    takes avx2-rank's search; two or more run the insertion over the kept distances.
 *    Above k = VK_MAX or N = VERT_NMAX the avx2-rank path runs.
 * float32 positions (pssim_knn_brute_f32, the float32 training path): the same sets by the float32
 * squared distance (each operation rounded to float32), ties to the lower index. On "avx2" the
 * same SIMD-across-agents search with 8 agents per __m256 (k <= VK_MAX, N <= VERT_NMAX; 32-bit
 * mask words; a lone changed lane ranked by rank_changed on its distances widened, exactly, to
 * double); everywhere else the portable search on the widened float32 distances.
 * docs/speed.md records why (measured).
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
int64_t pssim_knn_version(void) { return 8; }

/* workspace (doubles) needed at n agents and k neighbours: row, cd, ci, rk (n + 16 each), bd, bi, then
 * the avx2 path's distances (4 n: 4 lanes of doubles, or 8 of floats) and masks (4 lanes of one
 * 64-bit word per 64 agents, or float32's 8 lanes of one 32-bit word per 32 agents) */
int64_t pssim_knn_ws_size(int64_t n, int64_t k) { return 4 * (n + 16) + 2 * k + 8 + 4 * n + 4 * ((n + 31) / 32); }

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

/* -1 undecided, 0 portable, 1 AVX2 ranks (previous-set bound), 2 AVX2 across agents */
static int isa = -1;

int64_t pssim_knn_isa(int64_t want)
{
    /* want: -1 the best this CPU has, 0 portable, 1 avx2-rank, 2 avx2 (both refused without AVX2);
     * returns the path in use */
    int have_avx2 = 0;
#if PSSIM_X86
    __builtin_cpu_init();
    have_avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("popcnt");
#endif
    if (want == 0 || !have_avx2) isa = 0;
    else if (want == 1) isa = 1;
    else isa = 2;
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

/* agent i's set from its distances row (row[i] = +inf) when the previous one no longer holds: the
 * candidates d <= thr in ascending index, ranked, or selected by insertion above RANK_MAX */
static inline void select_portable(int64_t n, int k, int64_t i, double thr, const double *row, double *cd,
                                   int64_t *ci, int64_t *rk, double *bd, int64_t *bi, int64_t *nb)
{
    int cnt = 0;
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
        if (!(have_prev && cnt == k)) select_portable(n, k, i, thr, row, cd, ci, rk, bd, bi, nb);
        if (want_d2)
            for (int s = 0; s < k; s++) nd2[i * k + s] = row[nb[s]];
    }
}

/* float32 positions (pssim_knn_brute_f32) without the avx2 path: knn_portable's search on float32
 * distances, each widened (exactly) to double, so every comparison is the float32 one */
static void knn_portable_f32(int64_t n, int k, const float *px, const float *py, int64_t *nbrs, int have_prev,
                             double *ws, double *nd2, int want_d2)
{
    double *row, *cd, *bd;
    int64_t *ci, *rk, *bi;
    split_ws(ws, n, k, &row, &cd, &ci, &rk, &bd, &bi);
    for (int64_t i = 0; i < n; i++) {
        int64_t *nb = nbrs + i * k;
        const float xi = px[i], yi = py[i];
        float thr = have_prev ? 0.0f : INFINITY;
        if (have_prev)
            for (int s = 0; s < k; s++) {
                const float dx = px[nb[s]] - xi, dy = py[nb[s]] - yi;
                const float v = dx * dx + dy * dy;
                thr = v > thr ? v : thr;
            }
        int cnt = 0;
        for (int64_t j = 0; j < n; j++) {
            const float dx = px[j] - xi, dy = py[j] - yi;
            const float v = dx * dx + dy * dy;
            row[j] = v;
            cnt += v <= thr;
        }
        cnt -= row[i] <= thr; /* the agent itself */
        row[i] = INFINITY;
        if (!(have_prev && cnt == k)) select_portable(n, k, i, thr, row, cd, ci, rk, bd, bi, nb);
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

/* agent i's set when its previous one no longer holds (or there is none): the candidates d <= thr
 * (vt, 4 lanes of thr) of row (its squared distances, row[i] = +inf, +inf padding to a multiple of 4)
 * left-packed in ascending index, then ranked (or selected by insertion above RANK_MAX) */
__attribute__((target("avx2,popcnt"))) static inline void rank_changed(int64_t n, int k, int64_t i, __m256d vt,
                                                                const double *row, double *cd, int64_t *ci,
                                                                int64_t *rk, double *bd, int64_t *bi, int64_t *nb)
{
    const int64_t n4 = (n + 3) & ~(int64_t)3;
    /* left-pack the candidates (d <= thr, not i) in ascending index */
    int cnt = 0;
    __m256i jv = _mm256_set_epi64x(3, 2, 1, 0);
    const __m256i four = _mm256_set1_epi64x(4);
    for (int64_t j = 0; j < n4; j += 4) {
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
        if (!(have_prev && cnt == k)) rank_changed(n, k, i, vt, row, cd, ci, rk, bd, bi, nb);
        if (want_d2)
            for (int s = 0; s < k; s++) nd2[i * k + s] = row[nb[s]];
    }
}

/* ---- the avx2 path: SIMD across agents (header) ---- */
#define VK_MAX 12
/* above this many agents the avx2-rank path (measured: 10-25% faster at N = 300 and 1000 while the
 * sets are stable, docs/speed.md) */
#define VERT_NMAX 256
#define AVX2_FN __attribute__((target("avx2,popcnt")))
#define AVX2_INLINE static inline __attribute__((always_inline, target("avx2,popcnt")))

/* candidate j against the group's 4 agents: the squared distance d_ (NaN in the lane whose agent is j,
 * via SELF), kept in D[j] */
#define VERT_DIST(J, SELF)                                                                                   \
    const __m256d dx_ = _mm256_sub_pd(_mm256_broadcast_sd(px + (J)), xi);                                   \
    const __m256d dy_ = _mm256_sub_pd(_mm256_broadcast_sd(py + (J)), yi);                                   \
    __m256d d_ = _mm256_add_pd(_mm256_mul_pd(dx_, dx_), _mm256_mul_pd(dy_, dy_));                           \
    SELF;                                                                                                    \
    _mm256_storeu_pd(D + 4 * (J), d_)

/* the sorted insertion of the distances DV into B[0..K-1], one lane per agent */
#define VERT_INSERT(DV)                                                                                      \
    do {                                                                                                     \
        _Pragma("GCC unroll 16") for (int s = K - 1; s > 0; s--) B[s] =                                      \
            _mm256_min_pd(_mm256_max_pd(B[s - 1], (DV)), B[s]);                                              \
        B[0] = _mm256_min_pd((DV), B[0]);                                                                    \
    } while (0)

/* the same loop body over j before the group, the group itself (its own lane NaN) and j after it */
#define VERT_SCAN(BODY)                                                                                      \
    do {                                                                                                     \
        for (int64_t j = 0; j < i0; j++) { BODY((void)0); }                                                  \
        for (int64_t j = i0; j < i0 + nl; j++) {                                                             \
            BODY(d_ = _mm256_or_pd(d_, _mm256_castsi256_pd(_mm256_cmpeq_epi64(lanes, _mm256_set1_epi64x(j - i0))))); \
        }                                                                                                    \
        for (int64_t j = i0 + nl; j < n; j++) { BODY((void)0); }                                             \
    } while (0)

/* the set of lane l (agent i) from its masks M (ascending index), when they hold more or fewer than K
 * bits: a tie at v = B_(K-1) (every d < v, then the lowest-index d == v), or NaN positions */
static void vert_tie(const int K, int64_t W, int l, const double *D, const uint64_t *M, const double *Bs,
                     int64_t *nb)
{
    const double v = Bs[4 * (K - 1) + l];
    int lt = 0;
    for (int s = 0; s < K; s++) lt += Bs[4 * s + l] < v;
    const int need_eq = K - lt;
    int c = 0, eq = 0;
    for (int64_t w = 0; w < W && c < K; w++)
        for (uint64_t m = M[4 * w + l]; m && c < K; m &= m - 1) {
            const int64_t j = 64 * w + __builtin_ctzll(m);
            const double d = D[4 * j + l];
            if (d < v) nb[c++] = j;
            else if (eq < need_eq) { nb[c++] = j; eq++; }
        }
    for (; c < K; c++) nb[c] = 0; /* fewer than K others with a distance: only with NaN positions */
}

AVX2_INLINE void knn_vert_k(const int K, int64_t n, const double *px, const double *py, int64_t *nbrs, int have_prev,
                            double *ws, double *nd2, int want_d2)
{
    const int64_t W = (n + 63) >> 6;
    double *row, *cd, *bd; /* the avx2-rank path's workspace, for a group's lone changed agent */
    int64_t *ci, *rk, *bi;
    split_ws(ws, n, K, &row, &cd, &ci, &rk, &bd, &bi);
    double *D = ws + 4 * (n + 16) + 2 * K + 8; /* D[4 j + l]: squared distance of j to lane l's agent */
    uint64_t *M = (uint64_t *)(D + 4 * n);     /* M[4 w + l]: bit j - 64 w set when D[4 j + l] <= v */
    const int64_t n4 = (n + 3) & ~(int64_t)3;
    const __m256i lanes = _mm256_set_epi64x(3, 2, 1, 0);
    for (int64_t i0 = 0; i0 < n; i0 += 4) {
        const int nl = n - i0 < 4 ? (int)(n - i0) : 4;
        const int valid = (1 << nl) - 1;
        /* the lanes' agents (past n: agent n - 1 again, never written); set_pd, not a stack array,
         * whose 4 stores a 32-byte load would stall on */
        const int64_t a1 = nl > 1 ? i0 + 1 : n - 1, a2 = nl > 2 ? i0 + 2 : n - 1, a3 = nl > 3 ? i0 + 3 : n - 1;
        const __m256d xi = nl == 4 ? _mm256_loadu_pd(px + i0) : _mm256_set_pd(px[a3], px[a2], px[a1], px[i0]);
        const __m256d yi = nl == 4 ? _mm256_loadu_pd(py + i0) : _mm256_set_pd(py[a3], py[a2], py[a1], py[i0]);
        __m256d B[VK_MAX];
#pragma GCC unroll 16
        for (int s = 0; s < K; s++) B[s] = _mm256_set1_pd(INFINITY);
        int kept = 0; /* lanes whose previous set is still exact */
        if (have_prev) {
            /* as the other paths: the largest distance to last step's set bounds the k-th; exactly K
             * others within it are that set. One pass counts them and keeps the distances. */
            const int64_t *n0 = nbrs + i0 * K, *n1 = nbrs + a1 * K, *n2 = nbrs + a2 * K, *n3 = nbrs + a3 * K;
            __m256d vt = _mm256_setzero_pd(); /* prev_bound's arithmetic, 4 lanes */
#pragma GCC unroll 16
            for (int s = 0; s < K; s++) {
                const __m256d dx = _mm256_sub_pd(_mm256_set_pd(px[n3[s]], px[n2[s]], px[n1[s]], px[n0[s]]), xi);
                const __m256d dy = _mm256_sub_pd(_mm256_set_pd(py[n3[s]], py[n2[s]], py[n1[s]], py[n0[s]]), yi);
                vt = _mm256_max_pd(_mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy)), vt);
            }
            __m256i cnt = _mm256_setzero_si256();
#define VERT_COUNT(SELF)                                                                                     \
    VERT_DIST(j, SELF);                                                                                      \
    cnt = _mm256_sub_epi64(cnt, _mm256_castpd_si256(_mm256_cmp_pd(d_, vt, _CMP_LE_OQ)))
            VERT_SCAN(VERT_COUNT);
#undef VERT_COUNT
            kept = _mm256_movemask_pd(_mm256_castsi256_pd(_mm256_cmpeq_epi64(cnt, _mm256_set1_epi64x(K)))) & valid;
            const int changed = valid & ~kept;
            if (changed && !(changed & (changed - 1))) {
                /* one agent of the group changed (most groups that change at all while the swarm
                 * navigates): the per-agent search costs less than the group's insertion */
                const int l = __builtin_ctz(changed);
                const int64_t i = i0 + l;
                double ta[4];
                _mm256_storeu_pd(ta, vt);
                const __m256d vx = _mm256_set1_pd(px[i]), vy = _mm256_set1_pd(py[i]);
                int64_t j = 0;
                for (; j + 4 <= n; j += 4) {
                    const __m256d dx = _mm256_sub_pd(_mm256_loadu_pd(px + j), vx);
                    const __m256d dy = _mm256_sub_pd(_mm256_loadu_pd(py + j), vy);
                    _mm256_storeu_pd(row + j, _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy)));
                }
                for (; j < n; j++) {
                    const double dx = px[j] - px[i], dy = py[j] - py[i];
                    row[j] = dx * dx + dy * dy;
                }
                for (; j < n4; j++) row[j] = INFINITY;
                row[i] = INFINITY;
                rank_changed(n, K, i, _mm256_set1_pd(ta[l]), row, cd, ci, rk, bd, bi, nbrs + i * K);
                kept = valid;
            } else if (changed) {
                for (int64_t j = 0; j < n; j++) {
                    const __m256d d = _mm256_loadu_pd(D + 4 * j);
                    VERT_INSERT(d);
                }
            }
        } else {
            /* pass 1: the distances and the insertion in one scan */
#define VERT_DIST_INSERT(SELF)                                                                               \
    VERT_DIST(j, SELF);                                                                                      \
    VERT_INSERT(d_)
            VERT_SCAN(VERT_DIST_INSERT);
#undef VERT_DIST_INSERT
        }
        if (kept != valid) {
            /* pass 2: the masks of d_j <= v, 64 agents per word */
            const __m256d v = B[K - 1];
            for (int64_t w = 0; w < W; w++) {
                __m256i acc = _mm256_setzero_si256(), bit = _mm256_set1_epi64x(1);
                const int64_t je = 64 * w + 64 < n ? 64 * w + 64 : n;
                for (int64_t j = 64 * w; j < je; j++) {
                    const __m256i le =
                        _mm256_castpd_si256(_mm256_cmp_pd(_mm256_loadu_pd(D + 4 * j), v, _CMP_LE_OQ));
                    acc = _mm256_or_si256(acc, _mm256_and_si256(le, bit));
                    bit = _mm256_add_epi64(bit, bit);
                }
                _mm256_storeu_si256((__m256i *)(M + 4 * w), acc);
            }
        }
        for (int l = 0; l < nl; l++) {
            const int64_t i = i0 + l;
            int64_t *nb = nbrs + i * K;
            if (!((kept >> l) & 1)) {
                int tot = 0;
                for (int64_t w = 0; w < W; w++) tot += __builtin_popcountll(M[4 * w + l]);
                if (tot == K && W == 1) {
                    uint64_t m = M[l];
#pragma GCC unroll 16
                    for (int c = 0; c < K; c++) {
                        nb[c] = __builtin_ctzll(m);
                        m &= m - 1;
                    }
                } else if (tot == K) {
                    int c = 0;
                    for (int64_t w = 0; c < K; w++)
                        for (uint64_t m = M[4 * w + l]; m; m &= m - 1) nb[c++] = 64 * w + __builtin_ctzll(m);
                } else {
                    double Bs[4 * VK_MAX];
                    for (int s = 0; s < K; s++) _mm256_storeu_pd(Bs + 4 * s, B[s]);
                    vert_tie(K, W, l, D, M, Bs, nb);
                }
            }
            if (want_d2)
#pragma GCC unroll 16
                for (int c = 0; c < K; c++) nd2[i * K + c] = D[4 * nb[c] + l];
        }
    }
}

/* K a compile-time constant: the B_s stay in registers and the insertion is unrolled */
AVX2_FN static void knn_vert(int64_t n, int k, const double *px, const double *py, int64_t *nbrs, int have_prev,
                             double *ws, double *nd2, int want_d2)
{
    switch (k) {
#define VERT_CASE(KK) case KK: knn_vert_k(KK, n, px, py, nbrs, have_prev, ws, nd2, want_d2); break;
        VERT_CASE(1) VERT_CASE(2) VERT_CASE(3) VERT_CASE(4) VERT_CASE(5) VERT_CASE(6)
        VERT_CASE(7) VERT_CASE(8) VERT_CASE(9) VERT_CASE(10) VERT_CASE(11) VERT_CASE(12)
#undef VERT_CASE
    }
}

/* ---- the avx2 path for float32 positions: 8 agents per register (pssim_knn_brute_f32) ----
 * knn_vert_k's algorithm on __m256: the squared distances in float32 (dx*dx + dy*dy, no fused
 * multiply-add), kept in D[8 j + l]; the masks are 32-bit words (32 agents each, 8 lanes); a lone
 * changed lane takes rank_changed on its row of D widened (exactly) to double */

/* candidate j against the group's 8 agents (NaN in the lane whose agent is j, via SELF), kept in D[j] */
#define VERT8_DIST(J, SELF)                                                                                  \
    const __m256 dx_ = _mm256_sub_ps(_mm256_broadcast_ss(px + (J)), xi);                                    \
    const __m256 dy_ = _mm256_sub_ps(_mm256_broadcast_ss(py + (J)), yi);                                    \
    __m256 d_ = _mm256_add_ps(_mm256_mul_ps(dx_, dx_), _mm256_mul_ps(dy_, dy_));                            \
    SELF;                                                                                                    \
    _mm256_storeu_ps(D + 8 * (J), d_)

/* VERT_INSERT on 8 lanes (the same operand order: a NaN d leaves every B_s unchanged) */
#define VERT8_INSERT(DV)                                                                                     \
    do {                                                                                                     \
        _Pragma("GCC unroll 16") for (int s = K - 1; s > 0; s--) B[s] =                                      \
            _mm256_min_ps(_mm256_max_ps(B[s - 1], (DV)), B[s]);                                              \
        B[0] = _mm256_min_ps((DV), B[0]);                                                                    \
    } while (0)

#define VERT8_SCAN(BODY)                                                                                     \
    do {                                                                                                     \
        for (int64_t j = 0; j < i0; j++) { BODY((void)0); }                                                  \
        for (int64_t j = i0; j < i0 + nl; j++) {                                                             \
            BODY(d_ = _mm256_or_ps(d_, _mm256_castsi256_ps(_mm256_cmpeq_epi32(lanes, _mm256_set1_epi32((int)(j - i0)))))); \
        }                                                                                                    \
        for (int64_t j = i0 + nl; j < n; j++) { BODY((void)0); }                                             \
    } while (0)

#ifndef VERT8_LONE
#define VERT8_LONE 1
#endif

/* vert_tie for 8 lanes and 32-bit mask words */
static void vert8_tie(const int K, int64_t W, int l, const float *D, const uint32_t *M, const float *Bs, int64_t *nb)
{
    const float v = Bs[8 * (K - 1) + l];
    int lt = 0;
    for (int s = 0; s < K; s++) lt += Bs[8 * s + l] < v;
    const int need_eq = K - lt;
    int c = 0, eq = 0;
    for (int64_t w = 0; w < W && c < K; w++)
        for (uint32_t m = M[8 * w + l]; m && c < K; m &= m - 1) {
            const int64_t j = 32 * w + __builtin_ctz(m);
            const float d = D[8 * j + l];
            if (d < v) nb[c++] = j;
            else if (eq < need_eq) { nb[c++] = j; eq++; }
        }
    for (; c < K; c++) nb[c] = 0; /* fewer than K others with a distance: only with NaN positions */
}

AVX2_INLINE void knn_vert8_k(const int K, int64_t n, const float *px, const float *py, int64_t *nbrs, int have_prev,
                             double *ws, double *nd2, int want_d2)
{
    const int64_t W = (n + 31) >> 5;
    double *row, *cd, *bd;
    int64_t *ci, *rk, *bi;
    split_ws(ws, n, K, &row, &cd, &ci, &rk, &bd, &bi);
    float *D = (float *)(ws + 4 * (n + 16) + 2 * K + 8); /* D[8 j + l]: 8 n floats (4 n doubles) */
    uint32_t *M = (uint32_t *)(ws + 4 * (n + 16) + 2 * K + 8 + 4 * n); /* M[8 w + l]: bit j - 32 w */
    const int64_t n4 = (n + 3) & ~(int64_t)3;
    const __m256i lanes = _mm256_set_epi32(7, 6, 5, 4, 3, 2, 1, 0);
    for (int64_t i0 = 0; i0 < n; i0 += 8) {
        const int nl = n - i0 < 8 ? (int)(n - i0) : 8;
        const int valid = (1 << nl) - 1;
        int64_t a[8]; /* the lanes' agents (past n: agent n - 1 again, never written) */
        for (int l = 0; l < 8; l++) a[l] = l < nl ? i0 + l : n - 1;
        const __m256 xi = nl == 8 ? _mm256_loadu_ps(px + i0)
                                  : _mm256_set_ps(px[a[7]], px[a[6]], px[a[5]], px[a[4]], px[a[3]], px[a[2]],
                                                  px[a[1]], px[a[0]]);
        const __m256 yi = nl == 8 ? _mm256_loadu_ps(py + i0)
                                  : _mm256_set_ps(py[a[7]], py[a[6]], py[a[5]], py[a[4]], py[a[3]], py[a[2]],
                                                  py[a[1]], py[a[0]]);
        __m256 B[VK_MAX];
#pragma GCC unroll 16
        for (int s = 0; s < K; s++) B[s] = _mm256_set1_ps(INFINITY);
        int kept = 0;
        if (have_prev) {
            const int64_t *q0 = nbrs + a[0] * K, *q1 = nbrs + a[1] * K, *q2 = nbrs + a[2] * K, *q3 = nbrs + a[3] * K;
            const int64_t *q4 = nbrs + a[4] * K, *q5 = nbrs + a[5] * K, *q6 = nbrs + a[6] * K, *q7 = nbrs + a[7] * K;
            __m256 vt = _mm256_setzero_ps(); /* the bound: the largest distance to last step's set */
#pragma GCC unroll 16
            for (int s = 0; s < K; s++) {
                const __m256 dx = _mm256_sub_ps(_mm256_set_ps(px[q7[s]], px[q6[s]], px[q5[s]], px[q4[s]], px[q3[s]],
                                                              px[q2[s]], px[q1[s]], px[q0[s]]), xi);
                const __m256 dy = _mm256_sub_ps(_mm256_set_ps(py[q7[s]], py[q6[s]], py[q5[s]], py[q4[s]], py[q3[s]],
                                                              py[q2[s]], py[q1[s]], py[q0[s]]), yi);
                vt = _mm256_max_ps(_mm256_add_ps(_mm256_mul_ps(dx, dx), _mm256_mul_ps(dy, dy)), vt);
            }
            __m256i cnt = _mm256_setzero_si256();
#define VERT8_COUNT(SELF)                                                                                    \
    VERT8_DIST(j, SELF);                                                                                     \
    cnt = _mm256_sub_epi32(cnt, _mm256_castps_si256(_mm256_cmp_ps(d_, vt, _CMP_LE_OQ)))
            VERT8_SCAN(VERT8_COUNT);
#undef VERT8_COUNT
            kept = _mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpeq_epi32(cnt, _mm256_set1_epi32(K)))) & valid;
            const int changed = valid & ~kept;
            if (changed && __builtin_popcount(changed) <= VERT8_LONE) {
                /* few lanes changed: the per-agent search on each one's distances (already in D) */
                float ta[8];
                _mm256_storeu_ps(ta, vt);
                for (int ch = changed; ch; ch &= ch - 1) {
                    const int l = __builtin_ctz(ch);
                    const int64_t i = i0 + l;
                    for (int64_t j = 0; j < n; j++) row[j] = D[8 * j + l];
                    for (int64_t j = n; j < n4; j++) row[j] = INFINITY;
                    row[i] = INFINITY;
                    rank_changed(n, K, i, _mm256_set1_pd((double)ta[l]), row, cd, ci, rk, bd, bi, nbrs + i * K);
                }
                kept = valid;
            } else if (changed) {
                for (int64_t j = 0; j < n; j++) {
                    const __m256 d = _mm256_loadu_ps(D + 8 * j);
                    VERT8_INSERT(d);
                }
            }
        } else {
#define VERT8_DIST_INSERT(SELF)                                                                              \
    VERT8_DIST(j, SELF);                                                                                     \
    VERT8_INSERT(d_)
            VERT8_SCAN(VERT8_DIST_INSERT);
#undef VERT8_DIST_INSERT
        }
        if (kept != valid) {
            /* pass 2: the masks of d_j <= v, 32 agents per word */
            const __m256 v = B[K - 1];
            for (int64_t w = 0; w < W; w++) {
                __m256i acc = _mm256_setzero_si256(), bit = _mm256_set1_epi32(1);
                const int64_t je = 32 * w + 32 < n ? 32 * w + 32 : n;
                for (int64_t j = 32 * w; j < je; j++) {
                    const __m256i le = _mm256_castps_si256(_mm256_cmp_ps(_mm256_loadu_ps(D + 8 * j), v, _CMP_LE_OQ));
                    acc = _mm256_or_si256(acc, _mm256_and_si256(le, bit));
                    bit = _mm256_add_epi32(bit, bit);
                }
                _mm256_storeu_si256((__m256i *)(M + 8 * w), acc);
            }
        }
        for (int l = 0; l < nl; l++) {
            const int64_t i = i0 + l;
            int64_t *nb = nbrs + i * K;
            if (!((kept >> l) & 1)) {
                int tot = 0;
                for (int64_t w = 0; w < W; w++) tot += __builtin_popcount(M[8 * w + l]);
                if (tot == K && W <= 2) {
                    /* n <= 64: both words as one, K bits taken in a loop of fixed length (a loop
                     * over each word's bits mispredicted its exits: 17% of the kNN at N = 50) */
                    uint64_t m = (uint64_t)M[l] | (W == 2 ? (uint64_t)M[8 + l] << 32 : 0);
#pragma GCC unroll 16
                    for (int c = 0; c < K; c++) {
                        nb[c] = __builtin_ctzll(m);
                        m &= m - 1;
                    }
                } else if (tot == K) {
                    int c = 0;
                    for (int64_t w = 0; c < K; w++)
                        for (uint32_t m = M[8 * w + l]; m; m &= m - 1) nb[c++] = 32 * w + __builtin_ctz(m);
                } else {
                    float Bs[8 * VK_MAX];
                    for (int s = 0; s < K; s++) _mm256_storeu_ps(Bs + 8 * s, B[s]);
                    vert8_tie(K, W, l, D, M, Bs, nb);
                }
            }
            if (want_d2)
#pragma GCC unroll 16
                for (int c = 0; c < K; c++) nd2[i * K + c] = (double)D[8 * nb[c] + l];
        }
    }
}

AVX2_FN static void knn_vert8(int64_t n, int k, const float *px, const float *py, int64_t *nbrs, int have_prev,
                              double *ws, double *nd2, int want_d2)
{
    switch (k) {
#define VERT8_CASE(KK) case KK: knn_vert8_k(KK, n, px, py, nbrs, have_prev, ws, nd2, want_d2); break;
        VERT8_CASE(1) VERT8_CASE(2) VERT8_CASE(3) VERT8_CASE(4) VERT8_CASE(5) VERT8_CASE(6)
        VERT8_CASE(7) VERT8_CASE(8) VERT8_CASE(9) VERT8_CASE(10) VERT8_CASE(11) VERT8_CASE(12)
#undef VERT8_CASE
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
    if (isa == 2 && k <= VK_MAX && n <= VERT_NMAX) {
        knn_vert(n, (int)k, px, py, nbrs, have_prev != 0, ws, nd2, want_d2 != 0);
        return;
    }
    if (isa >= 1) {
        knn_avx2(n, (int)k, px, py, nbrs, have_prev != 0, ws, nd2, want_d2 != 0);
        return;
    }
#endif
    knn_portable(n, (int)k, px, py, nbrs, have_prev != 0, ws, nd2, want_d2 != 0);
}

/* pssim_knn_brute on float32 positions: the same sets by the float32 squared distance
 * dx*dx + dy*dy (each operation rounded to float32), ties to the lower index; nd2 (double) holds the
 * float32 distances. The avx2 path (8 lanes) for k <= VK_MAX and n <= VERT_NMAX, else the portable
 * search (avx2-rank has no float32 variant). ws as pssim_knn_brute's. */
void pssim_knn_brute_f32(int64_t n, int64_t k, const float *px, const float *py, int64_t *nbrs, int64_t have_prev,
                         double *ws, double *nd2, int64_t want_d2)
{
    if (isa < 0) pssim_knn_isa(-1);
#if PSSIM_X86
    if (isa == 2 && k <= VK_MAX && n <= VERT_NMAX) {
        knn_vert8(n, (int)k, px, py, nbrs, have_prev != 0, ws, nd2, want_d2 != 0);
        return;
    }
#endif
    knn_portable_f32(n, (int)k, px, py, nbrs, have_prev != 0, ws, nd2, want_d2 != 0);
}

/* ---- the H update (pssim.fast.step.h_update: the one implementation, called by name) ----
 *
 * upd[e] = sum_i R[i] G[i, e], added in agent order i = 0, 1, ... from +0.0 (G (n, P), rows padded
 * to P, a multiple of 8, with zeros); then upd * inv_c (inv_c != 1: the lazy glow's 1/c, a power of
 * two), upd / div_n (div_n != 1: "mean" aggregation); H = max((H - gamma (H - 1)) + upd, h_min)
 * (strictly greater kept, else h_min) for the ns*m entries; cum the row sums left to right for the
 * next draw. The same operations in the same order as the numba function it replaced (no FMA:
 * -ffp-contract=off), so bit for bit. AVX2: the sum over agents keeps 8 to 10 vectors of
 * accumulators in registers across the agents (upd is not loaded and stored per agent; the loop is
 * bound by reading G, 54 KB at N = 50, from L2); portable: the same sum one agent's row at a time.
 * T, the glow's, rewards' and draw's type, is double (pssim_h_update) or float (pssim_h_update_f32:
 * the sum over agents, inv_c and div_n rounded to float32); H, gamma, h_min and the row sums' running
 * totals are double in both (TH), the totals stored in T for the draw: at H ~ 3e5, late in a paper
 * run, float32's spacing (1/32) swallowed most increments and left the tables less certain
 * (docs/results/protocol_float32). */
#define H_TAIL(T, TH)                                                                                             \
    for (int64_t e = 0; e < ns * m; e++) { /* one pass: the scale, the mean, the damping, the floor */            \
        T u = upd[e];                                                                                             \
        if (inv_c != 1) u = u * inv_c;                                                                            \
        if (div_n != 1) u = u / div_n;                                                                            \
        TH h = (H[e] - gamma * (H[e] - (TH)1)) + (TH)u;                                                           \
        H[e] = h > h_min ? h : h_min;                                                                             \
    }                                                                                                             \
    int64_t s0 = 0;                                                                                               \
    for (; s0 + 9 <= ns; s0 += 9) { /* nine rows at once: nine independent add chains (each row's sum is left */ \
        TH r[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0}; /* to right: its chain is latency-bound; four rows at a time */   \
        const TH *h0 = H + s0 * m; /* were three passes of it) */                                                 \
        T *c0 = cum + s0 * m;                                                                                     \
        for (int64_t a = 0; a < m; a++) {                                                                         \
            _Pragma("GCC unroll 9") for (int j = 0; j < 9; j++) {                                                 \
                r[j] += h0[j * m + a];                                                                            \
                c0[j * m + a] = (T)r[j];                                                                          \
            }                                                                                                     \
        }                                                                                                         \
    }                                                                                                             \
    for (; s0 < ns; s0++) {                                                                                       \
        TH run = 0;                                                                                               \
        for (int64_t a = 0; a < m; a++) {                                                                         \
            run += H[s0 * m + a];                                                                                 \
            cum[s0 * m + a] = (T)run;                                                                             \
        }                                                                                                         \
    }

#define H_PORTABLE(NAME, T, TH)                                                                                    \
    static void NAME(int64_t n, int64_t P, int64_t ns, int64_t m, TH *H, const T *G, const T *R, T *upd, T *cum,    \
                     TH gamma, TH h_min, T div_n, T inv_c)                                                        \
    {                                                                                                             \
        for (int64_t e = 0; e < P; e++) upd[e] = 0;                                                               \
        for (int64_t i = 0; i < n; i++) {                                                                         \
            T r = R[i];                                                                                           \
            const T *g = G + i * P;                                                                               \
            for (int64_t e = 0; e < P; e++) upd[e] += r * g[e];                                                   \
        }                                                                                                         \
        H_TAIL(T, TH)                                                                                             \
    }
H_PORTABLE(h_update_portable, double, double)
H_PORTABLE(h_update_portable_f32, float, double)

#if PSSIM_X86
/* upd[e0 .. e0 + GB VW) = sum_i R[i] G[i, e], GB vectors of accumulators held in registers across the
 * agents (GB a constant after inlining: the loops unroll) */
#define H_BLOCK(NAME, T, VT, VW, SETZERO, BCAST, LOADU, STOREU, ADD, MUL)                                          \
    AVX2_FN static inline __attribute__((always_inline)) void NAME(int64_t n, int64_t P, const T *G, const T *R,  \
                                                                   T *upd, int64_t e0, const int GB)              \
    {                                                                                                             \
        VT acc[10];                                                                                               \
        _Pragma("GCC unroll 10") for (int g = 0; g < GB; g++) acc[g] = SETZERO();                                 \
        const T *gp = G + e0;                                                                                     \
        for (int64_t i = 0; i < n; i++, gp += P) {                                                                \
            VT r = BCAST(R + i);                                                                                  \
            _Pragma("GCC unroll 10") for (int g = 0; g < GB; g++) acc[g] = ADD(acc[g], MUL(r, LOADU(gp + g * VW)));\
        }                                                                                                         \
        _Pragma("GCC unroll 10") for (int g = 0; g < GB; g++) STOREU(upd + e0 + g * VW, acc[g]);                  \
    }
/* the H update: the P / VW vectors in groups of 8 to 10 (34 -> 8 + 8 + 8 + 10: no latency-bound pass
 * with one accumulator), then the tail (H_TAIL) */
#define H_AVX2(NAME, BLOCK, T, VW, TH)                                                                            \
    AVX2_FN static void NAME(int64_t n, int64_t P, int64_t ns, int64_t m, TH *H, const T *G, const T *R, T *upd,   \
                             T *cum, TH gamma, TH h_min, T div_n, T inv_c)                                        \
    {                                                                                                             \
        int64_t nv = P / VW, v0 = 0;                                                                              \
        while (v0 < nv) {                                                                                         \
            int64_t left = nv - v0;                                                                               \
            int gb = left <= 10 ? (int)left : (left >= 18 ? 8 : (int)((left + 1) / 2));                            \
            switch (gb) {                                                                                         \
            case 1: BLOCK(n, P, G, R, upd, v0 * VW, 1); break;                                                    \
            case 2: BLOCK(n, P, G, R, upd, v0 * VW, 2); break;                                                    \
            case 3: BLOCK(n, P, G, R, upd, v0 * VW, 3); break;                                                    \
            case 4: BLOCK(n, P, G, R, upd, v0 * VW, 4); break;                                                    \
            case 5: BLOCK(n, P, G, R, upd, v0 * VW, 5); break;                                                    \
            case 6: BLOCK(n, P, G, R, upd, v0 * VW, 6); break;                                                    \
            case 7: BLOCK(n, P, G, R, upd, v0 * VW, 7); break;                                                    \
            case 8: BLOCK(n, P, G, R, upd, v0 * VW, 8); break;                                                    \
            case 9: BLOCK(n, P, G, R, upd, v0 * VW, 9); break;                                                    \
            default: BLOCK(n, P, G, R, upd, v0 * VW, 10); break;                                                  \
            }                                                                                                     \
            v0 += gb;                                                                                             \
        }                                                                                                         \
        for (int64_t e0 = nv * VW; e0 < P; e0++) {                                                                \
            T a = 0;                                                                                              \
            for (int64_t i = 0; i < n; i++) a += R[i] * G[i * P + e0];                                            \
            upd[e0] = a;                                                                                          \
        }                                                                                                         \
        H_TAIL(T, TH)                                                                                             \
    }
H_BLOCK(h_block_avx2, double, __m256d, 4, _mm256_setzero_pd, _mm256_broadcast_sd, _mm256_loadu_pd, _mm256_storeu_pd,
        _mm256_add_pd, _mm256_mul_pd)
H_BLOCK(h_block_avx2_f32, float, __m256, 8, _mm256_setzero_ps, _mm256_broadcast_ss, _mm256_loadu_ps,
        _mm256_storeu_ps, _mm256_add_ps, _mm256_mul_ps)
H_AVX2(h_update_avx2, h_block_avx2, double, 4, double)
H_AVX2(h_update_avx2_f32, h_block_avx2_f32, float, 8, double)
#endif

/* the exported entries' dispatch: on x86-64 the AVX2 call when the path in use has AVX2, then return */
#if PSSIM_X86
#define IF_AVX2(CALL)                                                                                             \
    if (isa >= 1) {                                                                                               \
        CALL;                                                                                                     \
        return;                                                                                                   \
    }
#else
#define IF_AVX2(CALL)
#endif

#define H_ENTRY(NAME, T, TH, AVX, PORT)                                                                           \
    void NAME(int64_t n, int64_t P, int64_t ns, int64_t m, TH *H, const T *G, const T *R, T *upd, T *cum,          \
              TH gamma, TH h_min, T div_n, T inv_c)                                                               \
    {                                                                                                             \
        if (isa < 0) pssim_knn_isa(-1);                                                                           \
        IF_AVX2(AVX(n, P, ns, m, H, G, R, upd, cum, gamma, h_min, div_n, inv_c))                                  \
        PORT(n, P, ns, m, H, G, R, upd, cum, gamma, h_min, div_n, inv_c);                                         \
    }
H_ENTRY(pssim_h_update, double, double, h_update_avx2, h_update_portable)
H_ENTRY(pssim_h_update_f32, float, double, h_update_avx2_f32, h_update_portable_f32)

/* ---- the training rewards (pssim.fast.step.reward_all: the one implementation, called by name) ----
 *
 * For every agent after its move: d_now = sqrt(wx wx + wy wy) with (wx, wy) = (tx, ty) - (px, py); the
 * cosine o = num / den (0 when den = 0) with num, den = dotb[i], dprev[i] (cos_before: the heading
 * before the turn and the direction from the old position) or hx wx + hy wy, d_now; the distance term
 * w_d (dprev - d_now) / step, or w_d times its sign (sign_dist); R[i] = that + w_o o, or 0 with cone
 * when the target is outside the aligned cone after the move (hx wx + hy wy < cos_th d_now and
 * d_now != 0); then dprev[i] = d_now where live[i] != 0. Every operation as pssim.model's (no FMA),
 * branch-free per agent, so that GCC vectorises it across agents (inside numba's fused loop LLVM
 * left it scalar: docs/speed.md, "The step in passes"). T double or float (pssim_reward_all_f32). */
#define REWARD_BODY(T, SQRT)                                                                                      \
    for (int64_t i = 0; i < n; i++) {                                                                                 \
        T wx = tx - px[i], wy = ty - py[i];                                                                           \
        T d_now = SQRT(wx * wx + wy * wy);                                                                            \
        T dot = hx[i] * wx + hy[i] * wy;                                                                              \
        T dp = dprev[i], db = dotb[i]; /* loads and divisions unconditional: then GCC vectorises */                   \
        T num = cos_before ? db : dot;                                                                                \
        T den = cos_before ? dp : d_now;                                                                              \
        T o = den != 0 ? num / (den != 0 ? den : (T)1) : (T)0;                                                        \
        T dd = dp - d_now;                                                                                            \
        T sgn = (T)(dd > 0) - (T)(dd < 0); /* 1, -1 or 0 (NaN: 0), without branches */                                \
        T lin = w_d * dd / step;                                                                                      \
        T r = (sign_dist ? w_d * sgn : lin) + w_o * o;                                                                \
        int keep = (!cone) | (dot >= cos_th * d_now) | (d_now == 0);                                                  \
        R[i] = keep ? r : (T)0;                                                                                       \
        dprev[i] = live[i] != 0 ? d_now : dp;                                                                         \
    }
#define REWARD_FN(NAME, ATTR, T, SQRT)                                                                                \
    ATTR static void NAME(int64_t n, const T *restrict px, const T *restrict py, const T *restrict hx,             \
                          const T *restrict hy, T *restrict dprev, const T *restrict dotb, T *restrict R,         \
                          const int64_t *restrict live, T tx, T ty, T w_d, T w_o, T step, T cos_th, int cos_before, \
                          int sign_dist, int cone)                                                                \
    {                                                                                                             \
        REWARD_BODY(T, SQRT)                                                                                      \
    }
/* no-trapping-math lets GCC if-convert the compares and selects (the default assumes an FP compare may
 * trap, which keeps the loop scalar); it changes no result: no reassociation, no contraction */
#define NO_TRAP __attribute__((optimize("no-trapping-math")))
REWARD_FN(reward_portable, NO_TRAP, double, sqrt)
REWARD_FN(reward_portable_f32, NO_TRAP, float, sqrtf)
#if PSSIM_X86
REWARD_FN(reward_avx2, AVX2_FN NO_TRAP, double, sqrt)
REWARD_FN(reward_avx2_f32, AVX2_FN NO_TRAP, float, sqrtf)
#endif

#define REWARD_ENTRY(NAME, T, AVX, PORT)                                                                          \
    void NAME(int64_t n, const T *px, const T *py, const T *hx, const T *hy, T *dprev, const T *dotb, T *R,        \
              const int64_t *live, T tx, T ty, T w_d, T w_o, T step, T cos_th, int64_t cos_before,                \
              int64_t sign_dist, int64_t cone)                                                                    \
    {                                                                                                             \
        if (isa < 0) pssim_knn_isa(-1);                                                                           \
        IF_AVX2(AVX(n, px, py, hx, hy, dprev, dotb, R, live, tx, ty, w_d, w_o, step, cos_th, cos_before != 0,      \
                    sign_dist != 0, cone != 0))                                                                   \
        PORT(n, px, py, hx, hy, dprev, dotb, R, live, tx, ty, w_d, w_o, step, cos_th, cos_before != 0,             \
             sign_dist != 0, cone != 0);                                                                          \
    }
REWARD_ENTRY(pssim_reward_all, double, reward_avx2, reward_portable)
REWARD_ENTRY(pssim_reward_all_f32, float, reward_avx2_f32, reward_portable_f32)

/* ---- the percept, the action draw and the move (pssim.fast.step: percept_all's exact branch,
 * bin_states, pick_all, act_all; the one implementation, called by name) ----
 *
 * The percept (docs/model.md section 2, trig-free, no noise): u = the sum of an agent's k
 * neighbours' headings (nbrs (n, k), added in set order from +0.0), w = the target - its position;
 * a vector r is "aligned" when h.r >= cos_th |r| or r = 0, else "left" when h x r > 0, else
 * "right" (BIN: 1, 2, 0); the state is 3 s_n + s_t. The sums are gathered for a chunk of PCH agents
 * into stack buffers, then the chunk is binned in a branch-free loop GCC vectorises (its square
 * roots 4 or 8 at a time; no-trapping-math, which changes no result).
 * The draw (PICK): the smallest a with cum[s m + a] > u cum[s m + m - 1], else m - 1, as the
 * count of the a with cum[s m + a] <= u cum[s m + m - 1] (AVX2: whole-vector compares over the row).
 * act_all, one step's passes before the reward: the percepts first (with do_percept; they read
 * the neighbours' headings before any move), then per agent the draw; with live[i] the state and
 * action counted, else the action 0; with cos_before dotb[i] = h.(target - p) before the move;
 * the heading turned by the action's (cos_a, sin_a) (not renormalised) and a move of step, live
 * agents only. After the percepts each agent's values depend on its own inputs only, so one pass
 * in agent order gives what separate passes give (the counts are integers). The same operations in
 * the same order as the numba passes they replaced (no FMA: -ffp-contract=off), so bit for bit.
 * T double or float (the _f32 entries: every operation rounded to float32). */
#define PCH 256
#define ALIGNED(H0, H1, X, Y, NRM, COS) ((int64_t)(((H0) * (X) + (H1) * (Y) >= (COS) * (NRM)) | ((NRM) == 0)))
#define BIN(T, H0, H1, X, Y, NRM, COS)                                                                            \
    (ALIGNED(H0, H1, X, Y, NRM, COS) +                                                                            \
     (1 - ALIGNED(H0, H1, X, Y, NRM, COS)) * 2 * (int64_t)((H0) * (Y) - (H1) * (X) > 0))
#define PERCEPT_FN(NAME, ATTR, T, SQRT)                                                                           \
    ATTR static void NAME(int64_t n, int64_t k, const int64_t *restrict nbrs, const T *restrict px,              \
                          const T *restrict py, const T *restrict hx, const T *restrict hy, T tx, T ty, T cos_th,  \
                          int64_t *restrict states)                                                               \
    {                                                                                                             \
        T su[PCH], sv[PCH];                                                                                       \
        for (int64_t i0 = 0; i0 < n; i0 += PCH) {                                                                 \
            const int64_t c = n - i0 < PCH ? n - i0 : PCH;                                                        \
            for (int64_t l = 0; l < c; l++) {                                                                     \
                T ux = 0, uy = 0;                                                                                 \
                const int64_t *nb = nbrs + (i0 + l) * k;                                                          \
                for (int64_t s = 0; s < k; s++) {                                                                 \
                    ux += hx[nb[s]];                                                                              \
                    uy += hy[nb[s]];                                                                              \
                }                                                                                                 \
                su[l] = ux;                                                                                       \
                sv[l] = uy;                                                                                       \
            }                                                                                                     \
            for (int64_t l = 0; l < c; l++) {                                                                     \
                const int64_t i = i0 + l;                                                                         \
                const T ux = su[l], uy = sv[l], h0 = hx[i], h1 = hy[i], wx = tx - px[i], wy = ty - py[i];         \
                const T nn = SQRT(ux * ux + uy * uy), nt = SQRT(wx * wx + wy * wy);                               \
                states[i] = 3 * BIN(T, h0, h1, ux, uy, nn, cos_th) + BIN(T, h0, h1, wx, wy, nt, cos_th);          \
            }                                                                                                     \
        }                                                                                                         \
    }
/* the states of perceived vectors: agent i's heading, neighbour and target vectors at index i * st
 * of the six arrays (a latency ring's (n, 6) rows: st = 6) */
#define BINS_FN(NAME, ATTR, T, SQRT)                                                                              \
    ATTR static void NAME(int64_t n, int64_t st, const T *h0p, const T *h1p, const T *uxp, const T *uyp,          \
                          const T *wxp, const T *wyp, T cos_th, int64_t *restrict states)                         \
    {                                                                                                             \
        for (int64_t i = 0; i < n; i++) {                                                                         \
            const T h0 = h0p[i * st], h1 = h1p[i * st], ux = uxp[i * st], uy = uyp[i * st], wx = wxp[i * st],     \
                    wy = wyp[i * st];                                                                             \
            const T nn = SQRT(ux * ux + uy * uy), nt = SQRT(wx * wx + wy * wy);                                   \
            states[i] = 3 * BIN(T, h0, h1, ux, uy, nn, cos_th) + BIN(T, h0, h1, wx, wy, nt, cos_th);              \
        }                                                                                                         \
    }
#define PICK_PORTABLE(T, C, X, M, OUT)                                                                            \
    do {                                                                                                          \
        int64_t cnt_ = 0;                                                                                         \
        for (int64_t a_ = 0; a_ < (M); a_++) cnt_ += (C)[a_] <= (X);                                              \
        OUT = cnt_ < (M) ? cnt_ : (M) - 1;                                                                        \
    } while (0)
#if PSSIM_X86
/* whole vectors over the row; a last partial vector is the row's last VW entries with the lanes the
 * vectors before it counted masked off (no scalar tail); rows shorter than VW are counted one by one */
#define PICK_AVX2(T, C, X, M, OUT, VT, VW, BCAST, LOADU, CMPLE, MOVEMASK)                                         \
    do {                                                                                                          \
        const VT xv_ = BCAST(&(X));                                                                               \
        int64_t cnt_ = 0, a_ = 0;                                                                                 \
        if ((M) >= VW) {                                                                                          \
            for (; a_ + VW <= (M); a_ += VW) cnt_ += __builtin_popcount(MOVEMASK(CMPLE(LOADU((C) + a_), xv_)));    \
            if (a_ < (M))                                                                                         \
                cnt_ += __builtin_popcount(MOVEMASK(CMPLE(LOADU((C) + (M) - VW), xv_)) &                          \
                                           ~((1u << (VW - ((M) - a_))) - 1u));                                    \
        } else                                                                                                    \
            for (; a_ < (M); a_++) cnt_ += (C)[a_] <= (X);                                                        \
        OUT = cnt_ < (M) ? cnt_ : (M) - 1;                                                                        \
    } while (0)
#define CMPLE_PD(a, b) _mm256_cmp_pd(a, b, _CMP_LE_OQ)
#define CMPLE_PS(a, b) _mm256_cmp_ps(a, b, _CMP_LE_OQ)
#define PICK_AVX2_F64(T, C, X, M, OUT) \
    PICK_AVX2(T, C, X, M, OUT, __m256d, 4, _mm256_broadcast_sd, _mm256_loadu_pd, CMPLE_PD, _mm256_movemask_pd)
#define PICK_AVX2_F32(T, C, X, M, OUT) \
    PICK_AVX2(T, C, X, M, OUT, __m256, 8, _mm256_broadcast_ss, _mm256_loadu_ps, CMPLE_PS, _mm256_movemask_ps)
#endif
/* agent I's action into OUT: its state's row of running sums cum[s m ..], u = U[I] */
#define DRAW(T, PICK, I, OUT)                                                                                     \
    do {                                                                                                          \
        const T *c_ = cum + states[I] * m;                                                                        \
        const T x_ = U[I] * c_[m - 1];                                                                            \
        PICK(T, c_, x_, m, OUT);                                                                                  \
    } while (0)
#define PICKS_FN(NAME, ATTR, T, PICK)                                                                             \
    ATTR static void NAME(int64_t n, int64_t m, const T *restrict cum, const int64_t *restrict states,            \
                          const T *restrict U, int64_t *restrict acts)                                            \
    {                                                                                                             \
        for (int64_t i = 0; i < n; i++) DRAW(T, PICK, i, acts[i]);                                                \
    }
#define ACT_FN(NAME, ATTR, T, PICK, PERCEPT)                                                                      \
    ATTR static void NAME(int64_t n, int64_t k, int64_t m, const int64_t *restrict nbrs, T *restrict px,           \
                          T *restrict py, T *restrict hx, T *restrict hy, T tx0, T ty0, T cos_th, int do_percept, \
                          int64_t *restrict states, const T *restrict cum, const T *restrict U,                   \
                          const T *restrict cos_a, const T *restrict sin_a, const int64_t *restrict live,         \
                          int64_t *restrict acts, int64_t *restrict scount, int64_t *restrict acount,             \
                          T *restrict dotb, T step, int cos_before)                                               \
    {                                                                                                             \
        if (do_percept) PERCEPT(n, k, nbrs, px, py, hx, hy, tx0, ty0, cos_th, states);                            \
        for (int64_t i = 0; i < n; i++) {                                                                         \
            int64_t a;                                                                                            \
            DRAW(T, PICK, i, a);                                                                                  \
            if (cos_before) dotb[i] = hx[i] * (tx0 - px[i]) + hy[i] * (ty0 - py[i]);                              \
            if (live[i] != 0) {                                                                                   \
                const T ca = cos_a[a], sa = sin_a[a], h0 = hx[i], h1 = hy[i];                                     \
                const T nhx = ca * h0 - sa * h1, nhy = sa * h0 + ca * h1;                                         \
                px[i] = px[i] + step * nhx;                                                                       \
                py[i] = py[i] + step * nhy;                                                                       \
                hx[i] = nhx;                                                                                      \
                hy[i] = nhy;                                                                                      \
                scount[states[i]]++;                                                                              \
                acount[a]++;                                                                                      \
                acts[i] = a;                                                                                      \
            } else                                                                                                \
                acts[i] = 0;                                                                                      \
        }                                                                                                         \
    }
#define STEP_FNS(SFX, ATTR, T, SQRT, PICK)                                                                        \
    PERCEPT_FN(percept_##SFX, ATTR, T, SQRT)                                                                      \
    BINS_FN(bins_##SFX, ATTR, T, SQRT)                                                                            \
    PICKS_FN(picks_##SFX, ATTR, T, PICK)                                                                          \
    ACT_FN(act_##SFX, ATTR, T, PICK, percept_##SFX)
STEP_FNS(portable, NO_TRAP, double, sqrt, PICK_PORTABLE)
STEP_FNS(portable_f32, NO_TRAP, float, sqrtf, PICK_PORTABLE)
#if PSSIM_X86
STEP_FNS(avx2, AVX2_FN NO_TRAP, double, sqrt, PICK_AVX2_F64)
STEP_FNS(avx2_f32, AVX2_FN NO_TRAP, float, sqrtf, PICK_AVX2_F32)
#endif

#define STEP_ENTRIES(SFX, T)                                                                                      \
    void pssim_percept_all##SFX(int64_t n, int64_t k, const int64_t *nbrs, const T *px, const T *py, const T *hx,  \
                                const T *hy, T tx, T ty, T cos_th, int64_t *states)                               \
    {                                                                                                             \
        if (isa < 0) pssim_knn_isa(-1);                                                                           \
        IF_AVX2(percept_avx2##SFX(n, k, nbrs, px, py, hx, hy, tx, ty, cos_th, states))                            \
        percept_portable##SFX(n, k, nbrs, px, py, hx, hy, tx, ty, cos_th, states);                                \
    }                                                                                                             \
    void pssim_bin_states##SFX(int64_t n, int64_t st, const T *h0, const T *h1, const T *ux, const T *uy,          \
                               const T *wx, const T *wy, T cos_th, int64_t *states)                               \
    {                                                                                                             \
        if (isa < 0) pssim_knn_isa(-1);                                                                           \
        IF_AVX2(bins_avx2##SFX(n, st, h0, h1, ux, uy, wx, wy, cos_th, states))                                    \
        bins_portable##SFX(n, st, h0, h1, ux, uy, wx, wy, cos_th, states);                                        \
    }                                                                                                             \
    void pssim_pick_all##SFX(int64_t n, int64_t m, const T *cum, const int64_t *states, const T *U, int64_t *acts) \
    {                                                                                                             \
        if (isa < 0) pssim_knn_isa(-1);                                                                           \
        IF_AVX2(picks_avx2##SFX(n, m, cum, states, U, acts))                                                      \
        picks_portable##SFX(n, m, cum, states, U, acts);                                                          \
    }                                                                                                             \
    void pssim_act_all##SFX(int64_t n, int64_t k, int64_t m, const int64_t *nbrs, T *px, T *py, T *hx, T *hy,      \
                            T tx0, T ty0, T cos_th, int64_t do_percept, int64_t *states, const T *cum, const T *U, \
                            const T *cos_a, const T *sin_a, const int64_t *live, int64_t *acts, int64_t *scount,  \
                            int64_t *acount, T *dotb, T step, int64_t cos_before)                                 \
    {                                                                                                             \
        if (isa < 0) pssim_knn_isa(-1);                                                                           \
        IF_AVX2(act_avx2##SFX(n, k, m, nbrs, px, py, hx, hy, tx0, ty0, cos_th, do_percept != 0, states, cum, U,    \
                              cos_a, sin_a, live, acts, scount, acount, dotb, step, cos_before != 0))             \
        act_portable##SFX(n, k, m, nbrs, px, py, hx, hy, tx0, ty0, cos_th, do_percept != 0, states, cum, U, cos_a, \
                          sin_a, live, acts, scount, acount, dotb, step, cos_before != 0);                        \
    }
STEP_ENTRIES(, double)
STEP_ENTRIES(_f32, float)

/* ---- numpy's PCG64 uniforms (pssim.fast.rng: the fused loops' action uniforms, the same numbers) ----
 *
 * numpy's PCG64 (XSL-RR 128/64): state <- state * M + inc (mod 2^128), then the output
 * rotr64(hi ^ lo, state >> 122); a double is (x >> 11) 2^-53, a float32 (u >> 8) 2^-24 of a 32-bit
 * u, the low half of a 64-bit output first and the high half kept for the next float (numpy's
 * has_uint32 / uinteger). st = [state hi, state lo, inc hi, inc lo, has_uint32, uinteger], read and
 * written back. The LCG is one serial chain (a 128-bit multiply per output); four lanes each 4
 * outputs apart (state * M^4 + inc (M^3 + M^2 + M + 1)) give the same sequence with four chains in
 * flight. Returns 0, or -1 where the compiler has no 128-bit integers (the caller uses numpy). */
#ifdef __SIZEOF_INT128__
typedef unsigned __int128 pcg_u128;
#define PCG_MULT (((pcg_u128)0x2360ED051FC65DA4ULL << 64) | (pcg_u128)0x4385DF649FCCF645ULL)
static inline uint64_t pcg_out(pcg_u128 s)
{
    uint64_t x = (uint64_t)(s >> 64) ^ (uint64_t)s;
    unsigned r = (unsigned)(s >> 122);
    return (x >> r) | (x << ((64u - r) & 63u));
}
/* calls EMIT(i, x) for the count 64-bit outputs x in order, from state s (updated) */
#define PCG_RUN(count, EMIT)                                                                                      \
    do {                                                                                                          \
        int64_t i_ = 0;                                                                                           \
        if ((count) >= 8) {                                                                                       \
            pcg_u128 m2 = PCG_MULT * PCG_MULT, m4 = m2 * m2, c4 = inc * (1 + PCG_MULT + m2 + m2 * PCG_MULT);      \
            pcg_u128 s0 = s * PCG_MULT + inc, s1 = s0 * PCG_MULT + inc, s2 = s1 * PCG_MULT + inc;                  \
            pcg_u128 s3 = s2 * PCG_MULT + inc;                                                                    \
            for (; i_ + 4 <= (count); i_ += 4) {                                                                  \
                EMIT(i_, pcg_out(s0));                                                                            \
                EMIT(i_ + 1, pcg_out(s1));                                                                        \
                EMIT(i_ + 2, pcg_out(s2));                                                                        \
                EMIT(i_ + 3, pcg_out(s3));                                                                        \
                s = s3;                                                                                           \
                s0 = s0 * m4 + c4;                                                                                \
                s1 = s1 * m4 + c4;                                                                                \
                s2 = s2 * m4 + c4;                                                                                \
                s3 = s3 * m4 + c4;                                                                                \
            }                                                                                                     \
        }                                                                                                         \
        for (; i_ < (count); i_++) {                                                                              \
            s = s * PCG_MULT + inc;                                                                               \
            EMIT(i_, pcg_out(s));                                                                                 \
        }                                                                                                         \
    } while (0)
#define PCG_LOAD                                                                                                  \
    pcg_u128 s = ((pcg_u128)st[0] << 64) | st[1], inc = ((pcg_u128)st[2] << 64) | st[3];
#define PCG_STORE                                                                                                 \
    st[0] = (uint64_t)(s >> 64);                                                                                  \
    st[1] = (uint64_t)s;
#define EMIT_DOUBLE(i, x) out[i] = (double)((x) >> 11) * (1.0 / 9007199254740992.0)
#define U32_FLOAT(u) ((float)((uint32_t)(u) >> 8) * (1.0f / 16777216.0f)) /* numpy's next_float */
#define EMIT_PAIR(i, x)                                                                                           \
    do {                                                                                                          \
        uint64_t x_ = (x);                                                                                        \
        o[2 * (i)] = U32_FLOAT(x_);                                                                               \
        o[2 * (i) + 1] = U32_FLOAT(x_ >> 32);                                                                     \
        hi = x_ >> 32; /* numpy keeps each pair's high half in uinteger, consumed or not */                      \
    } while (0)

int64_t pssim_pcg64_fill(uint64_t *st, int64_t count, double *out)
{
    PCG_LOAD
    PCG_RUN(count, EMIT_DOUBLE);
    PCG_STORE
    return 0;
}

int64_t pssim_pcg64_fill_f32(uint64_t *st, int64_t count, float *out)
{
    PCG_LOAD
    int64_t j = 0;
    if (count > 0 && st[4]) { /* the high half kept from the last call */
        out[j++] = U32_FLOAT(st[5]);
        st[4] = 0; /* uinteger left as it was, as numpy leaves it */
    }
    int64_t pairs = (count - j) / 2;
    float *o = out + j;
    uint64_t hi = st[5];
    PCG_RUN(pairs, EMIT_PAIR);
    st[5] = hi;
    j += 2 * pairs;
    if (j < count) { /* an odd last float: the low half now, the high half kept */
        s = s * PCG_MULT + inc;
        uint64_t x = pcg_out(s);
        out[j] = U32_FLOAT(x);
        st[4] = 1;
        st[5] = x >> 32;
    }
    PCG_STORE
    return 0;
}
#else
int64_t pssim_pcg64_fill(uint64_t *st, int64_t count, double *out) { return -1; }
int64_t pssim_pcg64_fill_f32(uint64_t *st, int64_t count, float *out) { return -1; }
#endif

static struct PyModuleDef cknn_module = {PyModuleDef_HEAD_INIT, "_cknn",
                                         "pssim's compiled kNN (loaded by pssim.fast.cknn, not imported).", -1, NULL};

PyMODINIT_FUNC PyInit__cknn(void) { return PyModule_Create(&cknn_module); }
