#version 300 es
// The float accumulation target over the background colour (composite.wgsl): the splats were blended
// back to front onto transparent black with premultiplied alpha, so the background shows through by 1 - a.
precision highp float;
uniform highp sampler2D u_accumulated;
uniform vec3 u_background;
out vec4 out_color;
void main() {
  vec4 c = texelFetch(u_accumulated, ivec2(gl_FragCoord.xy), 0);
  out_color = vec4(c.rgb + (1.0 - c.a) * u_background, 1.0);
}
