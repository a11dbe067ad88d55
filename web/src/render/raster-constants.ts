/**
 * The rasteriser conventions every web renderer shares, defined once: the reference rasteriser's numbers
 * (server/strata/ops/rasterize_reference.py). The WGSL passes take them as `override`s (preprocess.ts,
 * splat-draw.ts), the WebGL2 shaders as #defines (webgl2/gl-program.ts), the CPU code imports them
 * (ewa-reference.ts, the sort worker's cull in webgl2/depth-sort.ts). raster-constants.test.ts pins them to
 * the Python definitions and checks that no shader or rasteriser types one as a literal.
 */
export const REFERENCE = {
  /** px^2 added to the 2D covariance (Mip-Splatting's 2D filter; 3DGS dilates by 0.3) */
  LOW_PASS: 0.1,
  /** the projection's Jacobian is taken at the centre clamped to this many half-frusta (as 3DGS) */
  FRUSTUM_CLAMP: 1.3,
  /** alpha below this is dropped */
  ALPHA_MIN: 1 / 255,
  /** alpha is clamped to this */
  ALPHA_MAX: 0.99,
  /** px; footprints up to this 3-sigma extent are splatted over a square of their larger extent */
  SMALL_RADIUS: 12,
  /** px; the 3-sigma extent's bound */
  MAX_RADIUS: 4096,
} as const;
