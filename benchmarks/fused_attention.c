/* Hand-fused masked multi-head graph attention core for benchmarks/fused_attention.py (not used by sb3_macd).
 *
 * The part of GraphAttentionHop between the projection z = W h and the ELU: per-head scores
 * e_ij = LeakyReLU(a_dst . z_i + a_src . z_j), attention m_ij exp(e_ij) / sum_k m_ik exp(e_ik), and messages
 * agg_i = sum_j att_ij z_j; with the backward pass by hand. One graph (batch element) per OpenMP iteration, so
 * everything stays in L1. Limits: N <= 64, heads <= 16.
 */
#include <math.h>
#include <string.h>
#include <stdlib.h>
/* Receiver and sender halves of every head's score for one graph: sd[i, k] = a_dst[k] . z_ik, ss likewise. */
static inline void scores(int N, int H, int D, const float *zb, const float *a_dst, const float *a_src, float *sd,
                          float *ss) {
    const int F = H * D;
    for (int i = 0; i < N; i++)
        for (int k = 0; k < H; k++) {
            float d = 0, s = 0;
            for (int c = 0; c < D; c++) {
                d += zb[i * F + k * D + c] * a_dst[k * D + c];
                s += zb[i * F + k * D + c] * a_src[k * D + c];
            }
            sd[i * H + k] = d;
            ss[i * H + k] = s;
        }
}

/* z: (B, N, H*D); mask: (B, N, N); a_dst, a_src: (H, D). Out: agg (B, N, H*D); att and q = att before the mask
   (B, H, N, N). */
void attention_forward(int B, int N, int H, int D, const float *z, const float *mask, const float *a_dst,
                       const float *a_src, float slope, float *agg, float *att, float *q) {
    const int F = H * D;
    #pragma omp parallel for schedule(static)
    for (int b = 0; b < B; b++) {
        float sd[64 * 16], ss[64 * 16];
        const float *zb = z + (long)b * N * F;
        const float *mb = mask + (long)b * N * N;
        float *ab = agg + (long)b * N * F;
        memset(ab, 0, sizeof(float) * N * F);
        scores(N, H, D, zb, a_dst, a_src, sd, ss);
        for (int k = 0; k < H; k++) {
            float *qb = q + (((long)b * H + k) * N) * N;
            float *tb = att + (((long)b * H + k) * N) * N;
            for (int i = 0; i < N; i++) {
                float emax = -INFINITY;
                for (int j = 0; j < N; j++) {
                    float e = sd[i * H + k] + ss[j * H + k];
                    e = e < 0 ? e * slope : e;
                    qb[i * N + j] = e;
                    emax = e > emax ? e : emax;
                }
                float total = 0;
                for (int j = 0; j < N; j++) { float x = expf(qb[i * N + j] - emax); qb[i * N + j] = x; total += mb[i * N + j] * x; }
                float inv = 1.0f / total;
                for (int j = 0; j < N; j++) {
                    float qq = qb[i * N + j] * inv;
                    qb[i * N + j] = qq;
                    float a = mb[i * N + j] * qq;
                    tb[i * N + j] = a;
                    const float *zj = zb + j * F + k * D;
                    float *ai = ab + i * F + k * D;
                    for (int c = 0; c < D; c++) ai[c] += a * zj[c];
                }
            }
        }
    }
}

void attention_backward(int B, int N, int H, int D, const float *g_agg, const float *z, const float *mask,
                        const float *a_dst, const float *a_src, float slope, const float *att, const float *q,
                        float *g_z, float *g_mask, float *g_adst, float *g_asrc) {
    /* g_adst, g_asrc: per-graph partials (B, H, D), summed by the caller in a fixed order. */
    const int F = H * D;
    #pragma omp parallel for schedule(static)
    for (int b = 0; b < B; b++) {
        float sd[64 * 16], ss[64 * 16], gsd[64 * 16], gss[64 * 16], gatt[64];
        const float *zb = z + (long)b * N * F;
        const float *gb = g_agg + (long)b * N * F;
        const float *mb = mask + (long)b * N * N;
        float *gzb = g_z + (long)b * N * F;
        float *gmb = g_mask + (long)b * N * N;
        memset(gzb, 0, sizeof(float) * N * F);
        memset(gmb, 0, sizeof(float) * N * N);
        memset(gsd, 0, sizeof(float) * N * H);
        memset(gss, 0, sizeof(float) * N * H);
        scores(N, H, D, zb, a_dst, a_src, sd, ss);
        for (int k = 0; k < H; k++) {
            const float *qb = q + (((long)b * H + k) * N) * N;
            const float *tb = att + (((long)b * H + k) * N) * N;
            for (int i = 0; i < N; i++) {
                const float *gi = gb + i * F + k * D;
                float dot = 0;
                for (int j = 0; j < N; j++) {
                    const float *zj = zb + j * F + k * D;
                    float acc = 0;
                    for (int c = 0; c < D; c++) acc += gi[c] * zj[c];
                    gatt[j] = acc;
                    dot += acc * tb[i * N + j];
                }
                for (int j = 0; j < N; j++) {
                    float a = tb[i * N + j];
                    float *gzj = gzb + j * F + k * D;
                    for (int c = 0; c < D; c++) gzj[c] += a * gi[c];
                    float gq = qb[i * N + j] * (gatt[j] - dot);
                    gmb[i * N + j] += gq;
                    float ge = mb[i * N + j] * gq;
                    if (sd[i * H + k] + ss[j * H + k] < 0) ge *= slope;
                    gsd[i * H + k] += ge;
                    gss[j * H + k] += ge;
                }
            }
        }
        float *gad = g_adst + (long)b * H * D, *gas = g_asrc + (long)b * H * D;
        memset(gad, 0, sizeof(float) * H * D); memset(gas, 0, sizeof(float) * H * D);
        for (int i = 0; i < N; i++)
            for (int k = 0; k < H; k++) {
                float gd = gsd[i * H + k], gs = gss[i * H + k];
                for (int c = 0; c < D; c++) {
                    float zz = zb[i * F + k * D + c];
                    gzb[i * F + k * D + c] += gd * a_dst[k * D + c] + gs * a_src[k * D + c];
                    gad[k * D + c] += gd * zz;
                    gas[k * D + c] += gs * zz;
                }
            }
    }
}
