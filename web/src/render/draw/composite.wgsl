// Composite: the float accumulation target over the background colour onto the canvas. The splats
// were blended back to front onto transparent black with premultiplied alpha, so the target holds
// (sum T_i alpha_i c_i, 1 - T); the background shows through by T.

@group(0) @binding(0) var accumulated: texture_2d<f32>;
@group(0) @binding(1) var<uniform> background: vec4f;

@vertex
fn vs(@builtin(vertex_index) vertex: u32) -> @builtin(position) vec4f {
  // one triangle over the whole target
  let uv = vec2f(f32((vertex << 1u) & 2u), f32(vertex & 2u));
  return vec4f(uv * 2.0 - 1.0, 0.0, 1.0);
}

@fragment
fn fs(@builtin(position) position: vec4f) -> @location(0) vec4f {
  let c = textureLoad(accumulated, vec2i(position.xy), 0);
  return vec4f(c.rgb + (1.0 - c.a) * background.rgb, 1.0);
}
