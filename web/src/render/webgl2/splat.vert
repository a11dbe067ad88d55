#version 300 es
// The WebGL2 twin of preprocess.wgsl + splat-draw.wgsl's vertex stage: one instance per Gaussian in the
// worker's back-to-front order, projected here per vertex (EWA with the Jacobian clamped to 1.3x the
// frustum, the LOW_PASS px^2 low-pass, the reference's culling and pixel box, SH colour in the model's frame).
// The camera is general (fx, fy, principal point) so an XR view's asymmetric projection works too.
// Constants are #defines prepended from gl-program.ts (REFERENCE, the Splat layout), and the SH basis
// constants (C1, C2, C3) from sh-constants.ts.
precision highp float;
precision highp int;
precision highp usampler2D;

uniform usampler2D u_splats;   // RGBA32UI: the Splat struct of gpu-layout.ts, 4 texels per Gaussian
uniform highp sampler2D u_sh;  // RGBA32F: SH floats, 4 per texel
uniform highp sampler2D u_models; // RGBA32F: 5 texels per model (matrix columns, [visible, fade, 0, 0])
uniform mat4 u_view;
uniform vec3 u_cam_pos;
uniform vec2 u_focal;     // fx, fy pixels
uniform vec2 u_principal; // cx, cy pixels (top-left origin)
uniform vec2 u_viewport;  // width, height pixels
uniform float u_near;

layout(location = 0) in uint a_index;

flat out vec2 v_mean;
flat out vec3 v_conic;
flat out vec4 v_color;
flat out vec2 v_box_lo;
flat out vec2 v_box_hi;

ivec2 at(uint texel, int width) {
  return ivec2(int(texel % uint(width)), int(texel / uint(width)));
}

uvec4 splat_texel(uint i, uint k) {
  return texelFetch(u_splats, at(i * 4u + k, textureSize(u_splats, 0).x), 0);
}

float sh_float(uint f) {
  vec4 t = texelFetch(u_sh, at(f >> 2u, textureSize(u_sh, 0).x), 0);
  return t[int(f & 3u)];
}

vec3 sh_coeff(uint base, uint k) {
  uint o = base + k * 3u;
  return vec3(sh_float(o), sh_float(o + 1u), sh_float(o + 2u));
}

// strata/ops/sh.py eval_sh: the 3DGS basis order, without the DC term (folded into the colour)
vec3 sh_color(vec3 color, uint base, uint degree, vec3 d) {
  vec3 c = color;
  if (degree == 0u || base == NO_SH) return c;
  float x = d.x, y = d.y, z = d.z;
  c += -C1 * y * sh_coeff(base, 0u) + C1 * z * sh_coeff(base, 1u) - C1 * x * sh_coeff(base, 2u);
  if (degree == 1u) return c;
  float xx = x * x, yy = y * y, zz = z * z;
  c += C2[0] * x * y * sh_coeff(base, 3u) + C2[1] * y * z * sh_coeff(base, 4u) + C2[2] * (2.0 * zz - xx - yy) * sh_coeff(base, 5u)
     + C2[3] * x * z * sh_coeff(base, 6u) + C2[4] * (xx - yy) * sh_coeff(base, 7u);
  if (degree == 2u) return c;
  c += C3[0] * y * (3.0 * xx - yy) * sh_coeff(base, 8u) + C3[1] * x * y * z * sh_coeff(base, 9u)
     + C3[2] * y * (4.0 * zz - xx - yy) * sh_coeff(base, 10u) + C3[3] * z * (2.0 * zz - 3.0 * xx - 3.0 * yy) * sh_coeff(base, 11u)
     + C3[4] * x * (4.0 * zz - xx - yy) * sh_coeff(base, 12u) + C3[5] * z * (xx - yy) * sh_coeff(base, 13u)
     + C3[6] * x * (xx - 3.0 * yy) * sh_coeff(base, 14u);
  return c;
}

mat3 quat_to_mat(vec4 q_in) {
  vec4 q = normalize(q_in);
  float x = q.x, y = q.y, z = q.z, w = q.w;
  return mat3(
    vec3(1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y)),
    vec3(2.0 * (x * y - w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z + w * x)),
    vec3(2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y)));
}

void cull() {
  gl_Position = vec4(0.0, 0.0, 2.0, 1.0); // outside the clip volume: nothing rasterises
}

void main() {
  uint i = a_index;
  uvec4 t0 = splat_texel(i, 0u);
  uvec4 t1 = splat_texel(i, 1u);
  uvec4 t2 = splat_texel(i, 2u);
  uvec4 t3 = splat_texel(i, 3u);
  vec3 position = uintBitsToFloat(t0.xyz);
  uint tag = t0.w;
  vec3 scale = uintBitsToFloat(t1.xyz);
  float opacity = uintBitsToFloat(t1.w);
  vec4 rotation = uintBitsToFloat(t2);
  vec3 base_color = uintBitsToFloat(t3.xyz);
  uint sh_base = t3.w;

  int model = int(tag & ((1u << MODEL_INDEX_BITS) - 1u));
  int mw = textureSize(u_models, 0).x;
  uint mb = uint(model) * 5u;
  mat4 matrix = mat4(texelFetch(u_models, at(mb, mw), 0), texelFetch(u_models, at(mb + 1u, mw), 0),
                     texelFetch(u_models, at(mb + 2u, mw), 0), texelFetch(u_models, at(mb + 3u, mw), 0));
  vec2 flags = texelFetch(u_models, at(mb + 4u, mw), 0).xy; // visible, fade
  if (flags.x == 0.0 || opacity <= ALPHA_MIN) { cull(); return; }
  opacity *= flags.y;
  vec3 world = (matrix * vec4(position, 1.0)).xyz;
  vec3 pc = (u_view * vec4(world, 1.0)).xyz;
  float z = -pc.z;
  if (z <= u_near) { cull(); return; }
  vec2 f = u_focal;
  vec2 size = u_viewport;
  vec2 mean = vec2(u_principal.x + f.x * pc.x / z, u_principal.y - f.y * pc.y / z);

  mat3 a = mat3(matrix[0].xyz, matrix[1].xyz, matrix[2].xyz);
  mat3 r = quat_to_mat(rotation);
  mat3 m = a * mat3(r[0] * scale.x, r[1] * scale.y, r[2] * scale.z);
  mat3 w = mat3(u_view[0].xyz, u_view[1].xyz, u_view[2].xyz);
  mat3 wm = w * m;
  mat3 cov_cam = wm * transpose(wm);

  // the frustum clamp: 1.3x the image's half extent on each side of the principal point
  vec2 lim_lo = -FRUSTUM_CLAMP * vec2(u_principal.x, size.y - u_principal.y) / f;
  vec2 lim_hi = FRUSTUM_CLAMP * vec2(size.x - u_principal.x, u_principal.y) / f;
  float tx = clamp(pc.x / z, lim_lo.x, lim_hi.x) * z;
  float ty = clamp(pc.y / z, lim_lo.y, lim_hi.y) * z;
  vec3 j0 = vec3(f.x / z, 0.0, f.x * tx / (z * z));
  vec3 j1 = vec3(0.0, -f.y / z, -f.y * ty / (z * z));
  vec3 cj0 = cov_cam * j0;
  vec3 cj1 = cov_cam * j1;
  float cxx = dot(j0, cj0) + LOW_PASS;
  float cxy = dot(j0, cj1);
  float cyy = dot(j1, cj1) + LOW_PASS;
  float det = cxx * cyy - cxy * cxy;
  if (!(det > 1e-12)) { cull(); return; }
  if (((tag >> ANTIALIASED_BIT) & 1u) == 1u) {
    opacity *= sqrt(max((cxx - LOW_PASS) * (cyy - LOW_PASS) - cxy * cxy, 0.0) / det);
    if (opacity <= ALPHA_MIN) { cull(); return; }
  }
  float half_diff = 0.5 * (cxx - cyy);
  float lambda = 0.5 * (cxx + cyy) + sqrt(max(half_diff * half_diff + cxy * cxy, 0.0));
  float radius = ceil(3.0 * sqrt(max(lambda, 0.0)));
  if (mean.x + radius <= 0.0 || mean.x - radius >= size.x || mean.y + radius <= 0.0 || mean.y - radius >= size.y) { cull(); return; }
  vec2 extent = min(ceil(3.0 * sqrt(vec2(cxx, cyy))), vec2(MAX_RADIUS));
  float largest = max(extent.x, extent.y);
  if (largest <= SMALL_RADIUS) extent = vec2(largest);

  vec3 dir = normalize(transpose(a) * (world - u_cam_pos));
  vec3 rgb = max(sh_color(base_color, sh_base, (tag >> SH_DEGREE_SHIFT) & 3u, dir), vec3(0.0));
  vec3 conic = vec3(cyy, -cxy, cxx) / det;

  // the quad: the reference's pixel box, or the ellipse's axis rectangle out to alpha = ALPHA_MIN if smaller
  vec2 corner = vec2(float(gl_VertexID & 1), float(gl_VertexID >> 1));
  vec2 box_lo = floor(mean) - extent;
  vec2 box_hi = floor(mean) + extent + 1.0;
  vec2 pixel = box_lo + corner * (box_hi - box_lo);
  float mid = 0.5 * (cxx + cyy);
  float disc = sqrt(max(0.25 * (cxx - cyy) * (cxx - cyy) + cxy * cxy, 0.0));
  float l1 = mid + disc;
  float l2 = max(mid - disc, 0.0);
  vec2 v1 = vec2(1.0, 0.0);
  if (abs(cxy) > 1e-9) v1 = normalize(vec2(cxy, l1 - cxx));
  else if (cyy > cxx) v1 = vec2(0.0, 1.0);
  vec2 v2 = vec2(-v1.y, v1.x);
  float reach = sqrt(2.0 * max(log(opacity / ALPHA_MIN), 0.0)) + 1e-3;
  float r1 = reach * sqrt(l1);
  float r2 = reach * sqrt(l2);
  vec2 box = box_hi - box_lo;
  if (4.0 * r1 * r2 < box.x * box.y) {
    vec2 s = corner * 2.0 - 1.0;
    pixel = mean + s.x * r1 * v1 + s.y * r2 * v2;
  }
  gl_Position = vec4(pixel.x / size.x * 2.0 - 1.0, 1.0 - pixel.y / size.y * 2.0, 0.0, 1.0);
  v_mean = mean;
  v_conic = conic;
  v_color = vec4(rgb, opacity);
  v_box_lo = box_lo;
  v_box_hi = box_hi;
}
