/* calibration_probe.cl -- element-wise entry point exposing the device functions of
 * calibration.h that read the __global calibration table, so tests/test_calibration.py can
 * compare each with its NumPy twin (brdfgen.cl.device_call cannot pass a __global table).
 * Element i: the pair (wi[i], wo[i]), the analytic value f[i] and the top lobe's t[i];
 * outputs row-major.
 */
#include "calibration.h"

__kernel void calibration_probe(__global const real *calib,
                                __global const real *wi_x, __global const real *wi_y,
                                __global const real *wi_z, __global const real *wo_x,
                                __global const real *wo_y, __global const real *wo_z,
                                __global const real *f_in, __global const real *top_in,
                                const int n_theta_h,
                                const int n_phi_h, const int relative,
                                __global real *coords, __global int *bin,
                                __global real *lookup, __global real *residual,
                                __global real *scale, __global real *brdf, const uint n)
{
    uint i = get_global_id(0);
    if (i >= n) return;
    real3 wi = (real3)(wi_x[i], wi_y[i], wi_z[i]);
    real3 wo = (real3)(wo_x[i], wo_y[i], wo_z[i]);
    real3 f = (real3)(f_in[3 * i], f_in[3 * i + 1], f_in[3 * i + 2]);
    real3 t = (real3)(top_in[3 * i], top_in[3 * i + 1], top_in[3 * i + 2]);
    real phi_i, u, phi_h;
    calibration_coords(wi, wo, relative, &phi_i, &u, &phi_h);
    coords[3 * i] = phi_i;
    coords[3 * i + 1] = u;
    coords[3 * i + 2] = phi_h;
    bin[i] = calibration_bin(wi, wo, n_theta_h, n_phi_h, relative);
    real3 a = calibration_lookup(calib, wi, wo);
    real3 r = calibration_residual(calib, wi, wo);
    real3 g = calibrated_brdf(calib, f, t, wi, wo);
    lookup[3 * i] = a.x;
    lookup[3 * i + 1] = a.y;
    lookup[3 * i + 2] = a.z;
    residual[3 * i] = r.x;
    residual[3 * i + 1] = r.y;
    residual[3 * i + 2] = r.z;
    real3 sc = calibration_energy_scale(calib, wi);
    scale[3 * i] = sc.x;
    scale[3 * i + 1] = sc.y;
    scale[3 * i + 2] = sc.z;
    brdf[3 * i] = g.x;
    brdf[3 * i + 1] = g.y;
    brdf[3 * i + 2] = g.z;
}
