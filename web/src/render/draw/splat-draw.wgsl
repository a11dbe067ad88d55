// Draw: one instance per visible Gaussian in back-to-front order (values[] from the sort), a quad over
// its footprint, the Gaussian falloff per pixel, premultiplied alpha.
// Per pixel this is rasterize_reference.py's splat(): power = -1/2 d^T conic d, alpha = min(0.99,
// o exp(power)), dropped where power > 0 or alpha < 1/255. Structs are prepended from gpu-layout.ts.

override ALPHA_MIN: f32;
override ALPHA_MAX: f32;

@group(0) @binding(0) var<uniform> camera: Camera;
@group(1) @binding(0) var<storage, read> projected: array<Projected>;
@group(1) @binding(1) var<storage, read> order: array<u32>;

struct Varyings {
  @builtin(position) position: vec4f,
  @location(0) @interpolate(flat) mean: vec2f,
  @location(1) @interpolate(flat) conic: vec3f,
  @location(2) @interpolate(flat) color: vec4f, // rgb, opacity
  @location(3) @interpolate(flat) box_lo: vec2f, // the reference's pixel box, whole pixels
  @location(4) @interpolate(flat) box_hi: vec2f,
};

// The quad is whichever is smaller: the reference's axis-aligned pixel box, or the rectangle along the
// ellipse's axes out to where alpha falls below ALPHA_MIN (no pixel outside it can pass the fragment
// test). The fragment test applies the box either way, so the pixels drawn are the reference's.
@vertex
fn vs(@builtin(vertex_index) vertex: u32, @builtin(instance_index) instance: u32) -> Varyings {
  let g = projected[order[instance]];
  let corner = vec2f(f32(vertex & 1u), f32(vertex >> 1u)); // triangle strip (0,0) (1,0) (0,1) (1,1)
  let box_lo = floor(g.mean) - g.extent;
  let box_hi = floor(g.mean) + g.extent + 1.0;
  var pixel = box_lo + corner * (box_hi - box_lo);

  let det_conic = g.conic.x * g.conic.z - g.conic.y * g.conic.y;
  let cxx = g.conic.z / det_conic;
  let cxy = -g.conic.y / det_conic;
  let cyy = g.conic.x / det_conic;
  let mid = 0.5 * (cxx + cyy);
  let disc = sqrt(max(0.25 * (cxx - cyy) * (cxx - cyy) + cxy * cxy, 0.0));
  let l1 = mid + disc;
  let l2 = max(mid - disc, 0.0);
  var v1 = vec2f(1.0, 0.0);
  if (abs(cxy) > 1e-9) {
    v1 = normalize(vec2f(cxy, l1 - cxx));
  } else if (cyy > cxx) {
    v1 = vec2f(0.0, 1.0);
  }
  let v2 = vec2f(-v1.y, v1.x);
  // alpha = o exp(power) >= ALPHA_MIN  <=>  -power <= ln(o / ALPHA_MIN); power = -r^2 / 2 in sigmas
  let reach = sqrt(2.0 * max(log(g.opacity / ALPHA_MIN), 0.0)) + 1e-3;
  let r1 = reach * sqrt(l1);
  let r2 = reach * sqrt(l2);
  let box = box_hi - box_lo;
  if (4.0 * r1 * r2 < box.x * box.y) {
    let s = corner * 2.0 - 1.0;
    pixel = g.mean + s.x * r1 * v1 + s.y * r2 * v2;
  }
  let ndc = vec2f(pixel.x / camera.viewport.x * 2.0 - 1.0, 1.0 - pixel.y / camera.viewport.y * 2.0);
  var out: Varyings;
  out.position = vec4f(ndc, 0.0, 1.0);
  out.mean = g.mean;
  out.conic = g.conic;
  out.color = vec4f(g.color, g.opacity);
  out.box_lo = box_lo;
  out.box_hi = box_hi;
  return out;
}

@fragment
fn fs(in: Varyings) -> @location(0) vec4f {
  // in.position.xy is the pixel centre (col + 0.5, row + 0.5), as in the reference
  if (any(in.position.xy < in.box_lo) || any(in.position.xy > in.box_hi)) {
    discard;
  }
  let d = in.position.xy - in.mean;
  let power = -0.5 * (in.conic.x * d.x * d.x + 2.0 * in.conic.y * d.x * d.y + in.conic.z * d.y * d.y);
  if (power > 0.0) {
    discard;
  }
  let alpha = min(ALPHA_MAX, in.color.a * exp(power));
  if (alpha < ALPHA_MIN) {
    discard;
  }
  return vec4f(in.color.rgb * alpha, alpha);
}
