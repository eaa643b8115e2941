/* bench_limits.cl -- the machine's limits on the same OpenCL device, for brdfgen bench perf:
 * a compute-bound FMA kernel and a write-bandwidth kernel.  No physics. */
#include "brdfgen_real.h"

/* 8 independent multiply-add chains of `iters` steps per work item: 2 flop each, so
 * 16 · iters flop per item.  Written as x * a + b, which clang contracts to the hardware
 * FMA; PoCL's fma() builtin is a slow library call (docs/platform.md §1).  The result is
 * written so nothing is optimised away. */
__kernel void fma_throughput(const int iters, const real a, const real b, __global real *out)
{
    int g = get_global_id(0);
    real x0 = (real)g * R(1e-7), x1 = x0 + R(0.1), x2 = x0 + R(0.2), x3 = x0 + R(0.3);
    real x4 = x0 + R(0.4), x5 = x0 + R(0.5), x6 = x0 + R(0.6), x7 = x0 + R(0.7);
    for (int i = 0; i < iters; ++i) {
        x0 = x0 * a + b; x1 = x1 * a + b; x2 = x2 * a + b; x3 = x3 * a + b;
        x4 = x4 * a + b; x5 = x5 * a + b; x6 = x6 * a + b; x7 = x7 * a + b;
    }
    out[g] = x0 + x1 + x2 + x3 + x4 + x5 + x6 + x7;
}

/* The same with explicit 64-byte vectors (16 floats / 8 doubles: one AVX-512 register,
 * several SIMD words elsewhere): what a kernel the compiler vectorises across cells can
 * reach.  The scalar kernel above measures what a kernel it does not vectorise can.
 * 8 chains × VLEN lanes × 2 flop per step. */
#if BRDFGEN_DOUBLE
typedef double8 realv;
#define VLEN 8
#else
typedef float16 realv;
#define VLEN 16
#endif
__kernel void fma_throughput_simd(const int iters, const real a, const real b,
                                  __global real *out)
{
    int g = get_global_id(0);
    realv x0 = (realv)((real)g * R(1e-7)), x1 = x0 + R(0.1), x2 = x0 + R(0.2);
    realv x3 = x0 + R(0.3), x4 = x0 + R(0.4), x5 = x0 + R(0.5), x6 = x0 + R(0.6);
    realv x7 = x0 + R(0.7);
    for (int i = 0; i < iters; ++i) {
        x0 = x0 * a + b; x1 = x1 * a + b; x2 = x2 * a + b; x3 = x3 * a + b;
        x4 = x4 * a + b; x5 = x5 * a + b; x6 = x6 * a + b; x7 = x7 * a + b;
    }
    realv s = x0 + x1 + x2 + x3 + x4 + x5 + x6 + x7;
    real t = R(0.0);
    for (int k = 0; k < VLEN; ++k) t += s[k];
    out[g] = t;
}

/* Square roots and divisions, the long-latency operations of the row kernel's G2
 * (table_rows.h: 2 vsqrt and 1 division per lobe and cell), written like it -- no loop,
 * no builtin call -- so that PoCL vectorises it across work items: 16 independent square
 * roots and 8 divisions per work item (24 operations). */
__kernel void sqrt_div_throughput(const real a, __global real *out)
{
    int g = get_global_id(0);
    real x = (real)g * R(1e-7) + a;
    real s0 = vsqrt(x + R(1.0)) + vsqrt(x + R(2.0)), s1 = vsqrt(x + R(3.0)) + vsqrt(x + R(4.0));
    real s2 = vsqrt(x + R(5.0)) + vsqrt(x + R(6.0)), s3 = vsqrt(x + R(7.0)) + vsqrt(x + R(8.0));
    real s4 = vsqrt(x + R(9.0)) + vsqrt(x + R(10.0)), s5 = vsqrt(x + R(11.0)) + vsqrt(x + R(12.0));
    real s6 = vsqrt(x + R(13.0)) + vsqrt(x + R(14.0)), s7 = vsqrt(x + R(15.0)) + vsqrt(x + R(16.0));
    real d0 = R(1.0) / (x + R(1.5)) + R(1.0) / (x + R(2.5));
    real d1 = R(1.0) / (x + R(3.5)) + R(1.0) / (x + R(4.5));
    real d2 = R(1.0) / (x + R(5.5)) + R(1.0) / (x + R(6.5));
    real d3 = R(1.0) / (x + R(7.5)) + R(1.0) / (x + R(8.5));
    out[g] = ((s0 + s1) + (s2 + s3)) + ((s4 + s5) + (s6 + s7)) + ((d0 + d1) + (d2 + d3));
}

/* Three planar output streams, like bake_table writes: 3 · sizeof(real) bytes per item. */
__kernel void write_bandwidth(const real v, __global real *a, __global real *b, __global real *c)
{
    int g = get_global_id(0);
    real x = v + (real)g;
    a[g] = x;
    b[g] = x + R(1.0);
    c[g] = x + R(2.0);
}
