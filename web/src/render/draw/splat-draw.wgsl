// Draw: one instance per visible Gaussian in back-to-front order (values[] from the sort), a quad over
// the reference's pixel box around floor(mean), the Gaussian falloff per pixel, premultiplied alpha.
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
};

@vertex
fn vs(@builtin(vertex_index) vertex: u32, @builtin(instance_index) instance: u32) -> Varyings {
  let g = projected[order[instance]];
  // triangle strip corners (0,0) (1,0) (0,1) (1,1) over [floor(mean) - extent, floor(mean) + extent + 1]
  let corner = vec2f(f32(vertex & 1u), f32(vertex >> 1u));
  let lo = floor(g.mean) - g.extent;
  let pixel = lo + corner * (2.0 * g.extent + 1.0);
  let ndc = vec2f(pixel.x / camera.viewport.x * 2.0 - 1.0, 1.0 - pixel.y / camera.viewport.y * 2.0);
  var out: Varyings;
  out.position = vec4f(ndc, 0.0, 1.0);
  out.mean = g.mean;
  out.conic = g.conic;
  out.color = vec4f(g.color, g.opacity);
  return out;
}

@fragment
fn fs(in: Varyings) -> @location(0) vec4f {
  // in.position.xy is the pixel centre (col + 0.5, row + 0.5), as in the reference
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
