/**
 * The WebGL2 renderer's 16-bit float accumulation target: splats blend premultiplied alpha into it and
 * composite.frag lays it over the background (where EXT_color_buffer_float exists). One per size; a new
 * size replaces it.
 */
export interface Accumulation {
  texture: WebGLTexture;
  framebuffer: WebGLFramebuffer;
  width: number;
  height: number;
}

export class AccumulationTarget {
  private current: Accumulation | null = null;

  constructor(private readonly gl: WebGL2RenderingContext) {}

  /** The target of this size (made, or remade, as needed). */
  sized(width: number, height: number): Accumulation {
    const gl = this.gl;
    const a = this.current;
    if (a && a.width === width && a.height === height) return a;
    this.destroy();
    const texture = gl.createTexture()!;
    gl.bindTexture(gl.TEXTURE_2D, texture);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.NEAREST);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.NEAREST);
    gl.texStorage2D(gl.TEXTURE_2D, 1, gl.RGBA16F, width, height);
    const framebuffer = gl.createFramebuffer()!;
    gl.bindFramebuffer(gl.FRAMEBUFFER, framebuffer);
    gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0, gl.TEXTURE_2D, texture, 0);
    const status = gl.checkFramebufferStatus(gl.FRAMEBUFFER);
    if (status !== gl.FRAMEBUFFER_COMPLETE) throw new Error(`the float accumulation target is incomplete (0x${status.toString(16)})`);
    this.current = { texture, framebuffer, width, height };
    return this.current;
  }

  destroy(): void {
    if (!this.current) return;
    this.gl.deleteTexture(this.current.texture);
    this.gl.deleteFramebuffer(this.current.framebuffer);
    this.current = null;
  }
}
