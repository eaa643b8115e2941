/* lut_lookup.cl -- lookups of a packed LUT (lut_lookup.h) at many points: the tests and the
 * LUT benchmark use it to check the device lookup against its twin and Dataset.sample;
 * the layered model calls lut_lookup3/4 directly from its own kernels. */
#include "lut_lookup.h"

__kernel void lut_lookup3_points(__global const real *lut, __global const real *x0,
                                 __global const real *x1, __global const real *x2,
                                 __global real *out, const int n)
{
    int i = get_global_id(0);
    if (i >= n) return;
    out[i] = lut_lookup3(lut, x0[i], x1[i], x2[i]);
}

__kernel void lut_lookup4_points(__global const real *lut, __global const real *x0,
                                 __global const real *x1, __global const real *x2,
                                 __global const real *x3, __global real *out, const int n)
{
    int i = get_global_id(0);
    if (i >= n) return;
    out[i] = lut_lookup4(lut, x0[i], x1[i], x2[i], x3[i]);
}
