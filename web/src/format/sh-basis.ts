/**
 * The real spherical-harmonics basis constants, degrees 0-3, in the 3DGS basis order (SPEC.md section 1):
 * the one table the web code and its shaders use. The WGSL and GLSL declarations are generated from it
 * (render/sh-constants.ts); sh-constants.test.ts pins it, and the generated shader text, to the Python
 * definition (server/strata/ops/sh.py).
 */
export const SH_BASIS = {
  /** Y_0^0 = 1 / (2 sqrt(pi)); base colour = 0.5 + C0 f_dc */
  C0: 0.28209479177387814,
  /** band 1: -C1 y, C1 z, -C1 x */
  C1: 0.4886025119029199,
  /** band 2: C2[0] xy, C2[1] yz, C2[2] (2zz - xx - yy), C2[3] xz, C2[4] (xx - yy) */
  C2: [1.0925484305920792, -1.0925484305920792, 0.31539156525252005, -1.0925484305920792, 0.5462742152960396],
  /** band 3: C3[0] y(3xx - yy), C3[1] xyz, C3[2] y(4zz - xx - yy), C3[3] z(2zz - 3xx - 3yy), C3[4] x(4zz - xx - yy),
   * C3[5] z(xx - yy), C3[6] x(xx - 3yy) */
  C3: [-0.5900435899266435, 2.890611442640554, -0.4570457994644658, 0.3731763325901154, -0.4570457994644658, 1.445305721320277, -0.5900435899266435],
} as const;
