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

/* For the small functions the per-pair loops are built of.  PoCL's inliner leaves a large
 * callee that is called from several work-item loop copies out of line, and a call inside
 * the work-item loop keeps the whole loop scalar (measured: an out-of-line per-pair helper
 * ran the single-interface kernel at 1/19 of its inlined speed). */
#define BRDFGEN_INLINE inline __attribute__((always_inline))

BRDFGEN_INLINE real sqr(real x) { return x * x; }

/* sqrt that returns 0 for the tiny negative arguments rounding produces near 0. */
inline real safe_sqrt(real x) { return sqrt(fmax(x, R(0.0))); }

BRDFGEN_INLINE real clamp01(real x) { return vfmin(vfmax(x, R(0.0)), R(1.0)); }

#endif
