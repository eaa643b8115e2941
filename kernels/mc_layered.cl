/* mc_layered.cl -- entry points of the Monte Carlo reference (mc_layered.h).
 *
 * Work is split into items that depend on nothing but their global item index (the launch
 * offset plus get_global_id), so any chunking and any work-group size give the same bits:
 *  - mc_eval_blocks: item = (pair, block of `block` consecutive samples); writes the block's
 *    sum and sum of squares of the per-sample estimates, summed in sample order.  The host
 *    adds the blocks in float64 (brdfgen/montecarlo.py).
 *  - mc_forward_records: item = (stream, sample); writes the exit record of one forward
 *    walk (direction, weight, deepest interface) for the host to histogram.
 * Inputs are structure-of-arrays (docs/platform.md §1); stack: mc_stack rows (mc_layered.h).
 */
#include "mc_layered.h"

__kernel void mc_eval_blocks(__global const real *wi_x, __global const real *wi_y,
                             __global const real *wi_z, __global const real *wo_x,
                             __global const real *wo_y, __global const real *wo_z,
                             __global const real *stack, const int n_interfaces,
                             const uint key0, const uint key1, const uint samples,
                             const uint block, const uint n_blocks, const int max_depth,
                             const ulong item_offset, const uint n_items,
                             __global real *sum_r, __global real *sum_g, __global real *sum_b,
                             __global real *sq_r, __global real *sq_g, __global real *sq_b)
{
    uint gid = get_global_id(0);
    if (gid >= n_items) return;
    ulong item = item_offset + gid;
    uint pair = (uint)(item / n_blocks);
    uint blk = (uint)(item % n_blocks);
    real3 wi = (real3)(wi_x[pair], wi_y[pair], wi_z[pair]);
    real3 wo = (real3)(wo_x[pair], wo_y[pair], wo_z[pair]);
    uint j0 = blk * block;
    uint j1 = min(j0 + block, samples);
    real3 s = mc_zero3(), q = mc_zero3();
    for (uint j = j0; j < j1; ++j) {
        mc_rng g = mc_rng_init(pair, j, MC_TAG_EVAL, key0, key1);
        real3 c = mc_eval_sample(stack, n_interfaces, wi, wo, max_depth, &g);
        s += c;
        q += c * c;
    }
    sum_r[gid] = s.x;
    sum_g[gid] = s.y;
    sum_b[gid] = s.z;
    sq_r[gid] = q.x;
    sq_g[gid] = q.y;
    sq_b[gid] = q.z;
}

__kernel void mc_forward_records(__global const real *wi_x, __global const real *wi_y,
                                 __global const real *wi_z, __global const real *stack,
                                 const int n_interfaces, const uint key0, const uint key1,
                                 const uint samples, const int max_depth,
                                 const ulong item_offset, const uint n_items,
                                 __global real *out_x, __global real *out_y,
                                 __global real *out_z, __global real *w_r, __global real *w_g,
                                 __global real *w_b, __global int *depth)
{
    uint gid = get_global_id(0);
    if (gid >= n_items) return;
    ulong item = item_offset + gid;
    uint stream = (uint)(item / samples);
    uint sample = (uint)(item % samples);
    real3 wi = (real3)(wi_x[stream], wi_y[stream], wi_z[stream]);
    mc_rng g = mc_rng_init(stream, sample, MC_TAG_FORWARD, key0, key1);
    real3 we, wt;
    int k = mc_forward_sample(stack, n_interfaces, wi, max_depth, &g, &we, &wt);
    out_x[gid] = we.x;
    out_y[gid] = we.y;
    out_z[gid] = we.z;
    w_r[gid] = wt.x;
    w_g[gid] = wt.y;
    w_b[gid] = wt.z;
    depth[gid] = k;
}
