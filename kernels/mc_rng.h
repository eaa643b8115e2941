/* mc_rng.h -- the counter-based random numbers of the Monte Carlo reference.
 *
 * Random123 Philox4x32-10 (Salmon, Moraes, Dror & Shaw 2011, "Parallel random numbers: as
 * easy as 1, 2, 3", SC'11), the copy PyOpenCL ships.  A random number is a pure function of
 * (key, counter): key = the 64-bit user seed, counter = (stream, sample, event, tag) with
 * stream = the direction (pair) index, sample = the sample index within that stream,
 * event = how many 4-number draws this sample has made so far, tag = which estimator
 * (MC_TAG_*).  So a result depends on the seed only -- never on the work-group layout, the
 * launch chunking or the device -- and the NumPy twin (brdfgen/reference/mc_rng.py) draws
 * the very same numbers.
 */
#ifndef BRDFGEN_MC_RNG_H
#define BRDFGEN_MC_RNG_H
#include "brdfgen_real.h"
#include <pyopencl-random123/philox.cl>

#define MC_TAG_EVAL 0u      /* pointwise estimator mc_evaluate (eye walk + light sample) */
#define MC_TAG_FORWARD 1u   /* forward walk of mc_albedo / mc_lobe */

typedef struct {
    uint stream, sample, event, tag;
    uint key0, key1;
} mc_rng;

/* One Philox4x32-10 block: four 32-bit words from a 4-word counter and a 2-word key. */
inline uint4 mc_philox4x32(uint4 ctr, uint2 key)
{
    philox4x32_ctr_t c = {{ctr.x, ctr.y, ctr.z, ctr.w}};
    philox4x32_key_t k = {{key.x, key.y}};
    philox4x32_ctr_t r = philox4x32(c, k);
    return (uint4)(r.v[0], r.v[1], r.v[2], r.v[3]);
}

/* A uniform number in [0, 1) from the top 24 bits of a word: exactly representable in
 * float and double, so both precisions (and the twin) consume identical values; never 1,
 * so -log(1 - u) and sqrt(u) stay finite. */
inline real mc_uniform(uint x)
{
    return (real)(x >> 8) * R(5.9604644775390625e-8);   /* 2^-24 */
}

inline mc_rng mc_rng_init(uint stream, uint sample, uint tag, uint key0, uint key1)
{
    mc_rng g;
    g.stream = stream;
    g.sample = sample;
    g.event = 0u;
    g.tag = tag;
    g.key0 = key0;
    g.key1 = key1;
    return g;
}

/* The next four uniforms of this sample's stream; advances the event counter by one. */
inline void mc_rng_next4(mc_rng *g, real *u)
{
    uint4 b = mc_philox4x32((uint4)(g->stream, g->sample, g->event, g->tag),
                            (uint2)(g->key0, g->key1));
    g->event += 1u;
    u[0] = mc_uniform(b.x);
    u[1] = mc_uniform(b.y);
    u[2] = mc_uniform(b.z);
    u[3] = mc_uniform(b.w);
}

#endif
