/* lut_lookup.h -- multilinear lookup into a LUT packed by brdfgen.lut.pack_for_device.
 *
 * The device sees a LUT as one flat array of reals: a small header describing every axis,
 * then the single-channel data.  Layout (indices into the array; d = 0 .. ndim-1 in data
 * order, the last axis fastest):
 *
 *     [0]              ndim
 *     [1 + 5 d + 0]    n_d        number of samples along axis d (>= 1)
 *     [1 + 5 d + 1]    warp       0 linear (u = x), 1 sqrt (u = sqrt x), 2 square (u = x²),
 *                                 3 log (u = ln x); samples are evenly spaced in u
 *     [1 + 5 d + 2]    sampling   0 cell centres (sample i at (i + ½)/n of [u_lo, u_hi]),
 *                                 1 nodes (sample i at i/(n − 1), both ends included)
 *     [1 + 5 d + 3]    u_lo       warp(range start)
 *     [1 + 5 d + 4]    u_hi       warp(range end); u_hi < u_lo for a descending axis
 *     [1 + 5 ndim ...] data       C order: ((i0 n1 + i1) n2 + i2) ... (lut_data_offset)
 *
 * Lookups take physical coordinates (μ, α, η, κ as the axes name them), clamp them to the
 * axis range, apply the warp and interpolate multilinearly in the warped coordinates, with
 * edge clamping: beyond the first/last cell centre the end sample is held, exactly as
 * brdfgen.io.Dataset.sample does (so twin, kernel and file reader agree).
 * Twin: brdfgen/reference/lut_lookup.py (same names; takes the packed numpy array).
 */
#ifndef BRDFGEN_LUT_LOOKUP_H
#define BRDFGEN_LUT_LOOKUP_H
#include "brdfgen_real.h"

#define LUT_HEADER_STRIDE 5
#define LUT_WARP_LINEAR 0
#define LUT_WARP_SQRT 1
#define LUT_WARP_SQUARE 2
#define LUT_WARP_LOG 3
#define LUT_SAMPLING_CENTERS 0
#define LUT_SAMPLING_NODES 1

/* Index of the first data value: after ndim and 5 reals per axis. */
inline int lut_data_offset(__global const real *lut)
{
    return 1 + LUT_HEADER_STRIDE * (int)lut[0];
}

/* u = warp(x), with x first clamped into the warp's domain (sqrt/square: x >= 0, log:
 * x > 0) so that out-of-range coordinates clamp instead of producing NaN. */
inline real lut_warp_forward(int warp, real x)
{
    if (warp == LUT_WARP_SQRT) return sqrt(fmax(x, R(0.0)));
    if (warp == LUT_WARP_SQUARE) return sqr(fmax(x, R(0.0)));
    if (warp == LUT_WARP_LOG) return log(fmax(x, REAL_MIN_POS));
    return x;
}

/* Continuous sample index of physical coordinate x on axis `axis`, clamped to
 * [0, n − 1]; *i0 gets the lower sample (<= n − 2 when n >= 2) and the return value the
 * weight of sample *i0 + 1. */
inline real lut_axis_weight(__global const real *lut, int axis, real x, int *i0)
{
    __global const real *a = lut + 1 + LUT_HEADER_STRIDE * axis;
    int n = (int)a[0];
    int warp = (int)a[1];
    int nodes = (int)a[2] == LUT_SAMPLING_NODES;
    real u_lo = a[3], u_hi = a[4];
    if (n <= 1 || !(u_hi != u_lo)) {
        *i0 = 0;
        return R(0.0);
    }
    real f = (lut_warp_forward(warp, x) - u_lo) / (u_hi - u_lo);   /* 0 .. 1 over the range */
    f = clamp01(f);
    real t = nodes ? f * (real)(n - 1) : f * (real)n - R(0.5);
    t = fmin(fmax(t, R(0.0)), (real)(n - 1));
    int i = (int)floor(t);
    i = min(i, n - 2);
    *i0 = i;
    return t - (real)i;
}

/* Number of samples along `axis` (the stride of the axes before it). */
inline int lut_axis_size(__global const real *lut, int axis)
{
    return (int)lut[1 + LUT_HEADER_STRIDE * axis];
}

/* Sample index i + 1 clamped to the axis (for n = 1 both corners are sample 0). */
inline int lut_upper(int i, int n)
{
    return min(i + 1, n - 1);
}

/* Channel c of a LUT packed one channel after the other, each as above (a multi-channel
 * model LUT: brdfgen.lut.model.packed_model_lut); channel 0 is the array itself. */
inline __global const real *lut_channel(__global const real *lut, int c)
{
    int size = lut_data_offset(lut);
    int cells = 1;
    for (int d = 0; d < (int)lut[0]; ++d) cells *= lut_axis_size(lut, d);
    return lut + c * (size + cells);
}

/* Trilinear lookup of a 3D LUT (ndim must be 3), coordinates in axis order. */
inline real lut_lookup3(__global const real *lut, real x0, real x1, real x2)
{
    int i0, i1, i2;
    real w0 = lut_axis_weight(lut, 0, x0, &i0);
    real w1 = lut_axis_weight(lut, 1, x1, &i1);
    real w2 = lut_axis_weight(lut, 2, x2, &i2);
    int n0 = lut_axis_size(lut, 0), n1 = lut_axis_size(lut, 1), n2 = lut_axis_size(lut, 2);
    int j0[2] = {i0, lut_upper(i0, n0)};
    int j1[2] = {i1, lut_upper(i1, n1)};
    int j2[2] = {i2, lut_upper(i2, n2)};
    real f0[2] = {R(1.0) - w0, w0};
    real f1[2] = {R(1.0) - w1, w1};
    real f2[2] = {R(1.0) - w2, w2};
    __global const real *data = lut + lut_data_offset(lut);
    real acc = R(0.0);
    for (int a = 0; a < 2; ++a)
        for (int b = 0; b < 2; ++b) {
            real wab = f0[a] * f1[b];
            int row = (j0[a] * n1 + j1[b]) * n2;
            acc += wab * (f2[0] * data[row + j2[0]] + f2[1] * data[row + j2[1]]);
        }
    return acc;
}

/* Quadrilinear lookup of a 4D LUT (ndim must be 4), coordinates in axis order. */
inline real lut_lookup4(__global const real *lut, real x0, real x1, real x2, real x3)
{
    int i0, i1, i2, i3;
    real w0 = lut_axis_weight(lut, 0, x0, &i0);
    real w1 = lut_axis_weight(lut, 1, x1, &i1);
    real w2 = lut_axis_weight(lut, 2, x2, &i2);
    real w3 = lut_axis_weight(lut, 3, x3, &i3);
    int n0 = lut_axis_size(lut, 0), n1 = lut_axis_size(lut, 1);
    int n2 = lut_axis_size(lut, 2), n3 = lut_axis_size(lut, 3);
    int j0[2] = {i0, lut_upper(i0, n0)};
    int j1[2] = {i1, lut_upper(i1, n1)};
    int j2[2] = {i2, lut_upper(i2, n2)};
    int j3[2] = {i3, lut_upper(i3, n3)};
    real f0[2] = {R(1.0) - w0, w0};
    real f1[2] = {R(1.0) - w1, w1};
    real f2[2] = {R(1.0) - w2, w2};
    real f3[2] = {R(1.0) - w3, w3};
    __global const real *data = lut + lut_data_offset(lut);
    real acc = R(0.0);
    for (int a = 0; a < 2; ++a)
        for (int b = 0; b < 2; ++b)
            for (int c = 0; c < 2; ++c) {
                real wabc = f0[a] * f1[b] * f2[c];
                int row = ((j0[a] * n1 + j1[b]) * n2 + j2[c]) * n3;
                acc += wabc * (f3[0] * data[row + j3[0]] + f3[1] * data[row + j3[1]]);
            }
    return acc;
}

#endif
