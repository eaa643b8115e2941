/* brdfgen_real.h -- the precision switch and the small helpers every kernel header uses.
 *
 * The build defines BRDFGEN_DOUBLE to 0 or 1 (brdfgen/cl/runtime.py); `real` is then float
 * or double and every header is written once for both.  Twin: brdfgen/reference/frame.py
 * holds the NumPy versions of the vector helpers.
 */
#ifndef BRDFGEN_REAL_H
#define BRDFGEN_REAL_H

#ifndef BRDFGEN_DOUBLE
#error "BRDFGEN_DOUBLE must be defined to 0 or 1 by the build options"
#endif

#if BRDFGEN_DOUBLE
#pragma OPENCL EXTENSION cl_khr_fp64 : enable
typedef double real;
typedef double2 real2;
typedef double3 real3;
typedef double4 real4;
#define R(x) (x)
#define REAL_EPS DBL_EPSILON
#define REAL_MIN_POS DBL_MIN
#else
typedef float real;
typedef float2 real2;
typedef float3 real3;
typedef float4 real4;
#define R(x) (x##f)
#define REAL_EPS FLT_EPSILON
#define REAL_MIN_POS FLT_MIN
#endif

#define BRDFGEN_PI R(3.14159265358979323846)
#define BRDFGEN_INV_PI R(0.31830988618379067154)

/* sqrt for loops the compiler should vectorise.  PoCL (pip build, LLVM's loop vectoriser)
 * cannot widen a call to an OpenCL builtin -- sqrt, fabs, fmin, rsqrt, native_* all block
 * vectorisation of the loop they are in -- while clang's __builtin_sqrt is the llvm.sqrt
 * intrinsic, which widens to vsqrtps/pd (measured: 2^24 sqrt 3.9e9/s against 1.3e9/s,
 * docs/performance.md).  Correctly rounded, so never less accurate than sqrt(). */
#if defined(__clang__) && defined(__has_builtin)
#if __has_builtin(__builtin_sqrtf) && __has_builtin(__builtin_sqrt)
#if BRDFGEN_DOUBLE
#define vsqrt(x) __builtin_sqrt(x)
#else
#define vsqrt(x) __builtin_sqrtf(x)
#endif
#endif
#endif
#ifndef vsqrt
#define vsqrt(x) sqrt(x)
#endif

/* fabs, fmin, fmax for the same loops: clang's builtins are the llvm.fabs / llvm.minnum /
 * llvm.maxnum intrinsics, which widen; OpenCL's fabs/fmin/fmax are calls PoCL leaves scalar
 * (docs/performance.md).  Same IEEE results (fmin/fmax return the non-NaN operand). */
#if defined(__clang__) && defined(__has_builtin)
#if __has_builtin(__builtin_fabsf) && __has_builtin(__builtin_fminf) && \
    __has_builtin(__builtin_fmaxf)
#if BRDFGEN_DOUBLE
#define vfabs(x) __builtin_fabs(x)
#define vfmin(a, b) __builtin_fmin(a, b)
#define vfmax(a, b) __builtin_fmax(a, b)
#else
#define vfabs(x) __builtin_fabsf(x)
#define vfmin(a, b) __builtin_fminf(a, b)
#define vfmax(a, b) __builtin_fmaxf(a, b)
#endif
#endif
#endif
#ifndef vfabs
#define vfabs(x) fabs(x)
#define vfmin(a, b) fmin(a, b)
#define vfmax(a, b) fmax(a, b)
#endif

/* Loops over a tile of cells or pairs (refracted_rows.h, eval_brdf.cl's tiled pair kernel)
 * and the functions that hold them.  On a CPU with AVX-512 clang's loop pragma asks for 16
 * float lanes and min_vector_width(512) lets LLVM keep them in one 512-bit register (PoCL's
 * LLVM otherwise vectorises with 256-bit registers there, 8 floats); measured 14 % less
 * time per pair (docs/performance.md "Third pass"), and the refracted row kernel's tiles
 * gain alike.  Elsewhere (float64, other CPUs, other compilers) both are empty. */
#if defined(__clang__) && defined(__AVX512F__) && !BRDFGEN_DOUBLE
#define BRDFGEN_TILE_LOOP _Pragma("clang loop vectorize_width(16)")
#define BRDFGEN_TILE_FUNCTION __attribute__((min_vector_width(512)))
#else
#define BRDFGEN_TILE_LOOP
#define BRDFGEN_TILE_FUNCTION
#endif

/* For the small functions the per-pair loops are built of.  PoCL's inliner leaves a large
 * callee that is called from several work-item loop copies out of line, and a call inside
 * the work-item loop keeps the whole loop scalar (measured: an out-of-line per-pair helper
 * ran the single-interface kernel at 1/19 of its inlined speed). */
#define BRDFGEN_INLINE inline __attribute__((always_inline))

BRDFGEN_INLINE real sqr(real x) { return x * x; }

/* sqrt that returns 0 for the tiny negative arguments rounding produces near 0. */
inline real safe_sqrt(real x) { return sqrt(fmax(x, R(0.0))); }

BRDFGEN_INLINE real clamp01(real x) { return vfmin(vfmax(x, R(0.0)), R(1.0)); }

/* exp and log for the same loops.  PoCL's exp/log are calls that keep the loop scalar, and
 * clang's __builtin_expf/logf become one libm call per element; in float32 these are
 * Cephes' expf and logf (Moshier 1989, "Methods and Programs for Mathematical Functions";
 * expf.c, logf.c: Cody-Waite reduction and the minimax polynomials, ≤ 2 ulp) in plain
 * arithmetic, bit casts and selects, which widen.  vexp: 0 below −87.3 (where expf is
 * subnormal), arguments above 88 are not used (the callers' are ≤ 0).  vlog: for
 * positive normal x.  float64 keeps exp and log. */
#if BRDFGEN_DOUBLE
#define vexp(x) exp(x)
#define vlog(x) log(x)
#else
BRDFGEN_INLINE float vexp(float x)
{
    float t = x * 1.44269504088896341f;                     /* x / ln 2 */
    int n = (int)(t + (t >= 0.0f ? 0.5f : -0.5f));
    n = n < 127 ? n : 127;
    n = n > -126 ? n : -126;
    float r = x - (float)n * 0.693359375f;                  /* ln 2 in two parts */
    r = r - (float)n * -2.12194440e-4f;
    float p = (((((1.9875691500e-4f * r + 1.3981999507e-3f) * r + 8.3334519073e-3f) * r
                 + 4.1665795894e-2f) * r + 1.6666665459e-1f) * r + 5.0000001201e-1f)
              * (r * r) + r + 1.0f;
    float e = p * as_float((n + 127) << 23);               /* p 2^n */
    return x < -87.33654475f ? 0.0f : e;
}

BRDFGEN_INLINE float vlog(float x)
{
    int ix = as_int(x);
    int e = ((ix >> 23) & 0xff) - 126;
    float m = as_float((ix & 0x007fffff) | 0x3f000000);    /* x = m 2^e, m in [0.5, 1) */
    int low = m < 0.707106781186547524f;
    e = low ? e - 1 : e;
    m = low ? m + m - 1.0f : m - 1.0f;
    float z = m * m;
    float y = ((((((((7.0376836292e-2f * m - 1.1514610310e-1f) * m + 1.1676998740e-1f) * m
                    - 1.2420140846e-1f) * m + 1.4249322787e-1f) * m - 1.6668057665e-1f) * m
                 + 2.0000714765e-1f) * m - 2.4999993993e-1f) * m + 3.3333331174e-1f) * m * z;
    float fe = (float)e;
    y += -2.12194440e-4f * fe;
    y += -0.5f * z;
    return m + y + 0.693359375f * fe;
}
#endif

#endif
