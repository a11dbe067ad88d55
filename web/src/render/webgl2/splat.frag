#version 300 es
// Per pixel, rasterize_reference.py's splat(): power = -1/2 d^T conic d, alpha = min(0.99, o exp(power)),
// dropped where power > 0 or alpha < 1/255; premultiplied output (splat-draw.wgsl's fs).
precision highp float;

uniform vec4 u_target; // this view's viewport in the framebuffer: x, y (bottom-left origin), width, height

flat in vec2 v_mean;
flat in vec3 v_conic;
flat in vec4 v_color;
flat in vec2 v_box_lo;
flat in vec2 v_box_hi;

out vec4 out_color;

void main() {
  // the pixel centre in the view's image coordinates (top-left origin, centres at +0.5), as in the reference
  vec2 p = vec2(gl_FragCoord.x - u_target.x, u_target.y + u_target.w - gl_FragCoord.y);
  if (any(lessThan(p, v_box_lo)) || any(greaterThan(p, v_box_hi))) discard;
  vec2 d = p - v_mean;
  float power = -0.5 * (v_conic.x * d.x * d.x + 2.0 * v_conic.y * d.x * d.y + v_conic.z * d.y * d.y);
  if (power > 0.0) discard;
  float alpha = min(ALPHA_MAX, v_color.a * exp(power));
  if (alpha < ALPHA_MIN) discard;
  out_color = vec4(v_color.rgb * alpha, alpha);
}
