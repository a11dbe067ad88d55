/**
 * The draw pass (splat-draw.wgsl): instanced quads, one per visible Gaussian in sorted order,
 * blended back to front with premultiplied alpha into a float target (16-bit float, so hundreds of
 * overlapping splats do not accumulate 8-bit rounding), then composited over the background onto
 * the canvas (composite.wgsl). Owns the target: call destroy().
 */
import { WGSL_STRUCTS } from '../gpu-layout';
import { REFERENCE } from '../raster-constants';
import compositeSource from './composite.wgsl?raw';
import source from './splat-draw.wgsl?raw';

export const ACCUMULATION_FORMAT: GPUTextureFormat = 'rgba16float';

export class SplatDrawPass {
  private readonly pipeline: GPURenderPipeline;
  private readonly compositePipeline: GPURenderPipeline;
  private readonly layouts: { camera: GPUBindGroupLayout; splats: GPUBindGroupLayout; composite: GPUBindGroupLayout };
  private readonly background: GPUBuffer;
  private target: GPUTexture | null = null;
  private compositeGroup: GPUBindGroup | null = null;
  private splatGroup: GPUBindGroup | null = null;

  constructor(private readonly device: GPUDevice, cameraLayout: GPUBindGroupLayout, canvasFormat: GPUTextureFormat) {
    const V = GPUShaderStage.VERTEX;
    const F = GPUShaderStage.FRAGMENT;
    this.layouts = {
      camera: cameraLayout,
      splats: device.createBindGroupLayout({
        label: 'draw splats',
        entries: [{ binding: 0, visibility: V, buffer: { type: 'read-only-storage' } }, { binding: 1, visibility: V, buffer: { type: 'read-only-storage' } }],
      }),
      composite: device.createBindGroupLayout({
        label: 'composite',
        entries: [{ binding: 0, visibility: F, texture: { sampleType: 'unfilterable-float' } }, { binding: 1, visibility: F, buffer: { type: 'uniform' } }],
      }),
    };
    const module = device.createShaderModule({ label: 'splat-draw', code: `${WGSL_STRUCTS}\n${source}` });
    const premultiplied: GPUBlendComponent = { srcFactor: 'one', dstFactor: 'one-minus-src-alpha', operation: 'add' };
    this.pipeline = device.createRenderPipeline({
      label: 'splat-draw',
      layout: device.createPipelineLayout({ label: 'splat-draw', bindGroupLayouts: [this.layouts.camera, this.layouts.splats] }),
      vertex: { module, entryPoint: 'vs', constants: { ALPHA_MIN: REFERENCE.ALPHA_MIN } },
      fragment: {
        module,
        entryPoint: 'fs',
        constants: { ALPHA_MIN: REFERENCE.ALPHA_MIN, ALPHA_MAX: REFERENCE.ALPHA_MAX },
        targets: [{ format: ACCUMULATION_FORMAT, blend: { color: premultiplied, alpha: premultiplied } }],
      },
      primitive: { topology: 'triangle-strip' },
    });
    const composite = device.createShaderModule({ label: 'composite', code: compositeSource });
    this.compositePipeline = device.createRenderPipeline({
      label: 'composite',
      layout: device.createPipelineLayout({ label: 'composite', bindGroupLayouts: [this.layouts.composite] }),
      vertex: { module: composite, entryPoint: 'vs' },
      fragment: { module: composite, entryPoint: 'fs', targets: [{ format: canvasFormat }] },
      primitive: { topology: 'triangle-list' },
    });
    this.background = device.createBuffer({ label: 'background colour', size: 16, usage: GPUBufferUsage.UNIFORM | GPUBufferUsage.COPY_DST });
    this.setBackground([0, 0, 0]);
  }

  setBackground(rgb: [number, number, number]): void {
    this.device.queue.writeBuffer(this.background, 0, new Float32Array([...rgb, 1]));
  }

  bindSplats(projected: GPUBuffer, order: GPUBuffer): void {
    this.splatGroup = this.device.createBindGroup({
      label: 'draw splats',
      layout: this.layouts.splats,
      entries: [{ binding: 0, resource: { buffer: projected } }, { binding: 1, resource: { buffer: order } }],
    });
  }

  encode(encoder: GPUCommandEncoder, camera: GPUBindGroup, drawArgs: GPUBuffer, canvas: GPUTexture, timestampWrites?: GPURenderPassTimestampWrites): void {
    if (!this.splatGroup) throw new Error('draw inputs are not bound');
    const target = this.targetFor(canvas.width, canvas.height);
    const pass = encoder.beginRenderPass({
      label: 'splat-draw',
      colorAttachments: [{ view: target.createView(), loadOp: 'clear', clearValue: [0, 0, 0, 0], storeOp: 'store' }],
      timestampWrites,
    });
    pass.setPipeline(this.pipeline);
    pass.setBindGroup(0, camera);
    pass.setBindGroup(1, this.splatGroup);
    pass.drawIndirect(drawArgs, 0);
    pass.end();
    const out = encoder.beginRenderPass({
      label: 'composite',
      colorAttachments: [{ view: canvas.createView(), loadOp: 'clear', clearValue: [0, 0, 0, 1], storeOp: 'store' }],
    });
    out.setPipeline(this.compositePipeline);
    out.setBindGroup(0, this.compositeGroup!);
    out.draw(3);
    out.end();
  }

  destroy(): void {
    this.target?.destroy();
    this.background.destroy();
  }

  private targetFor(width: number, height: number): GPUTexture {
    if (this.target && this.target.width === width && this.target.height === height) return this.target;
    this.target?.destroy();
    this.target = this.device.createTexture({
      label: 'splat accumulation',
      size: [width, height],
      format: ACCUMULATION_FORMAT,
      usage: GPUTextureUsage.RENDER_ATTACHMENT | GPUTextureUsage.TEXTURE_BINDING,
    });
    this.compositeGroup = this.device.createBindGroup({
      label: 'composite',
      layout: this.layouts.composite,
      entries: [{ binding: 0, resource: this.target.createView() }, { binding: 1, resource: { buffer: this.background } }],
    });
    return this.target;
  }
}
