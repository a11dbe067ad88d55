// Preprocess: one thread per Gaussian. Model -> world (its layer / object matrix), world -> camera,
// 3D covariance from scale + rotation, EWA projection with the Jacobian clamped to 1.3x the frustum and
// the LOW_PASS px^2 low-pass (strata/ops/rasterize_reference.py project()), the reference's culling (near,
// det, 3-sigma radius outside the image, alpha <= 1/255), colour from SH in the model's frame, and a
// back-to-front key (distance from the camera, as the server sorts). Visible Gaussians are compacted through an atomic counter.
// The structs (Camera, Splat, Model, Projected) are prepended from gpu-layout.ts, the SH basis constants
// (C1, C2, C3) from sh-constants.ts.

override WORKGROUP_SIZE: u32;
override LOW_PASS: f32;
override ALPHA_MIN: f32;
override SMALL_RADIUS: f32;
override MAX_RADIUS: f32;
override FRUSTUM_CLAMP: f32; // 1.3
override MODEL_INDEX_BITS: u32; // Splat.model bit fields (gpu-layout.ts)
override SH_DEGREE_SHIFT: u32;
override ANTIALIASED_BIT: u32;

@group(0) @binding(0) var<uniform> camera: Camera;
@group(1) @binding(0) var<storage, read> splats: array<Splat>;
@group(1) @binding(1) var<storage, read> sh: array<f32>;
@group(1) @binding(2) var<storage, read> models: array<Model>;
@group(2) @binding(0) var<storage, read_write> projected: array<Projected>;
@group(2) @binding(1) var<storage, read_write> keys: array<u32>;
@group(2) @binding(2) var<storage, read_write> values: array<u32>;
@group(2) @binding(3) var<storage, read_write> visible_count: array<atomic<u32>>;


fn sh_coeff(base: u32, k: u32) -> vec3f {
  let o = base + k * 3u;
  return vec3f(sh[o], sh[o + 1u], sh[o + 2u]);
}

// strata/ops/sh.py eval_sh: the 3DGS basis order, without the DC term (folded into `color`)
fn sh_color(color: vec3f, base: u32, degree: u32, d: vec3f) -> vec3f {
  var c = color;
  if (degree == 0u || base == 0xffffffffu) {
    return c;
  }
  let x = d.x; let y = d.y; let z = d.z;
  c += -C1 * y * sh_coeff(base, 0u) + C1 * z * sh_coeff(base, 1u) - C1 * x * sh_coeff(base, 2u);
  if (degree == 1u) {
    return c;
  }
  let xx = x * x; let yy = y * y; let zz = z * z;
  c += C2[0] * x * y * sh_coeff(base, 3u) + C2[1] * y * z * sh_coeff(base, 4u) + C2[2] * (2.0 * zz - xx - yy) * sh_coeff(base, 5u)
     + C2[3] * x * z * sh_coeff(base, 6u) + C2[4] * (xx - yy) * sh_coeff(base, 7u);
  if (degree == 2u) {
    return c;
  }
  c += C3[0] * y * (3.0 * xx - yy) * sh_coeff(base, 8u) + C3[1] * x * y * z * sh_coeff(base, 9u)
     + C3[2] * y * (4.0 * zz - xx - yy) * sh_coeff(base, 10u) + C3[3] * z * (2.0 * zz - 3.0 * xx - 3.0 * yy) * sh_coeff(base, 11u)
     + C3[4] * x * (4.0 * zz - xx - yy) * sh_coeff(base, 12u) + C3[5] * z * (xx - yy) * sh_coeff(base, 13u)
     + C3[6] * x * (xx - 3.0 * yy) * sh_coeff(base, 14u);
  return c;
}

fn quat_to_mat(q_in: vec4f) -> mat3x3f {
  let q = normalize(q_in);
  let x = q.x; let y = q.y; let z = q.z; let w = q.w;
  // columns of the row-major matrix in rasterize_reference.quaternion_to_matrix
  return mat3x3f(
    vec3f(1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y)),
    vec3f(2.0 * (x * y - w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z + w * x)),
    vec3f(2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y)),
  );
}

// depth keys ascend back to front: far (large distance) first; it is > 0 here, so its float bits are monotonic
fn depth_key(z: f32) -> u32 {
  return ~bitcast<u32>(z);
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn preprocess(@builtin(global_invocation_id) gid: vec3u, @builtin(num_workgroups) groups: vec3u) {
  let i = gid.x + gid.y * groups.x * WORKGROUP_SIZE;
  if (i >= camera.splatCount) {
    return;
  }
  let s = splats[i];
  let model = models[s.model & ((1u << MODEL_INDEX_BITS) - 1u)];
  if (model.visible == 0u || s.opacity <= ALPHA_MIN) {
    return;
  }
  let world = (model.matrix * vec4f(s.position, 1.0)).xyz;
  let pc = (camera.view * vec4f(world, 1.0)).xyz;
  let z = -pc.z;
  if (z <= camera.near) {
    return;
  }
  let focal = camera.focal;
  let size = camera.viewport;
  let mean = vec2f(size.x * 0.5 + focal * pc.x / z, size.y * 0.5 - focal * pc.y / z);

  // Sigma = M M^T with M = A R S (A the model's linear part), then W Sigma W^T in camera space
  let a = mat3x3f(model.matrix[0].xyz, model.matrix[1].xyz, model.matrix[2].xyz);
  let r = quat_to_mat(s.rotation);
  let m = a * mat3x3f(r[0] * s.scale.x, r[1] * s.scale.y, r[2] * s.scale.z);
  let w = mat3x3f(camera.view[0].xyz, camera.view[1].xyz, camera.view[2].xyz);
  let wm = w * m;
  let cov_cam = wm * transpose(wm);

  let lim = FRUSTUM_CLAMP * 0.5 * size / focal;
  let tx = clamp(pc.x / z, -lim.x, lim.x) * z;
  let ty = clamp(pc.y / z, -lim.y, lim.y) * z;
  // J (2x3) as the columns of a 3x2 matrix's transpose: rows j0, j1
  let j0 = vec3f(focal / z, 0.0, focal * tx / (z * z));
  let j1 = vec3f(0.0, -focal / z, -focal * ty / (z * z));
  let cj0 = cov_cam * j0;
  let cj1 = cov_cam * j1;
  let cxx = dot(j0, cj0) + LOW_PASS;
  let cxy = dot(j0, cj1);
  let cyy = dot(j1, cj1) + LOW_PASS;
  let det = cxx * cyy - cxy * cxy;
  if (!(det > 1e-12)) {
    return;
  }
  // mip-splatting files were trained with the low-pass folded into opacity: compensate (the reference has no such files)
  var opacity = s.opacity * model.fade;
  if (((s.model >> ANTIALIASED_BIT) & 1u) == 1u) {
    opacity *= sqrt(max((cxx - LOW_PASS) * (cyy - LOW_PASS) - cxy * cxy, 0.0) / det);
    if (opacity <= ALPHA_MIN) {
      return;
    }
  }
  let half_diff = 0.5 * (cxx - cyy);
  let lambda = 0.5 * (cxx + cyy) + sqrt(max(half_diff * half_diff + cxy * cxy, 0.0));
  let radius = ceil(3.0 * sqrt(max(lambda, 0.0)));
  if (mean.x + radius <= 0.0 || mean.x - radius >= size.x || mean.y + radius <= 0.0 || mean.y - radius >= size.y) {
    return;
  }
  // the reference's per-axis 3-sigma box, square when small
  var extent = min(ceil(3.0 * sqrt(vec2f(cxx, cyy))), vec2f(MAX_RADIUS));
  let largest = max(extent.x, extent.y);
  if (largest <= SMALL_RADIUS) {
    extent = vec2f(largest);
  }

  // view direction in the model's frame (A is a rotation times a uniform scale: A^T is A^-1 up to scale)
  let dir = normalize(transpose(a) * (world - camera.position));
  let rgb = max(sh_color(s.color, s.shBase, (s.model >> SH_DEGREE_SHIFT) & 3u, dir), vec3f(0.0));

  let slot = atomicAdd(&visible_count[0], 1u);
  projected[slot] = Projected(mean, extent, vec3f(cyy, -cxy, cxx) / det, opacity, rgb, i);
  keys[slot] = depth_key(length(pc)); // distance from the camera, not z: the server rasterisers' order (rasterize_reference.SORT)
  values[slot] = slot;
}

// after preprocess: the instanced draw's arguments (4 vertices, one instance per visible Gaussian)
@group(0) @binding(1) var<storage, read> final_count: array<u32>;
@group(0) @binding(2) var<storage, read_write> draw_args: array<u32>;

@compute @workgroup_size(1)
fn write_draw_args() {
  draw_args[0] = 4u;
  draw_args[1] = final_count[0];
  draw_args[2] = 0u;
  draw_args[3] = 0u;
}
