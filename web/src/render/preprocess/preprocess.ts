/**
 * The preprocess compute pass (preprocess.wgsl): projects every Gaussian, writes the visible ones'
 * Projected structs, depth keys and indices (compacted by an atomic counter), then the draw's
 * indirect arguments. Owns its output buffers (sized to the store's capacity): call destroy().
 */
import { ANTIALIASED_BIT, MODEL_INDEX_BITS, PROJECTED, SH_DEGREE_SHIFT, WGSL_STRUCTS } from '../gpu-layout';
import { REFERENCE } from '../raster-constants';
import { WGSL_SH_BASIS } from '../sh-constants';
import source from './preprocess.wgsl?raw';

export const PREPROCESS_WORKGROUP = 256;
const MAX_GROUPS_X = 65535;

export class PreprocessPass {
  readonly visibleCount: GPUBuffer;
  readonly drawArgs: GPUBuffer;
  projected: GPUBuffer | null = null;
  private readonly pipeline: GPUComputePipeline;
  private readonly argsPipeline: GPUComputePipeline;
  private readonly argsGroup: GPUBindGroup;
  private outputGroup: GPUBindGroup | null = null;
  readonly layouts: { camera: GPUBindGroupLayout; scene: GPUBindGroupLayout; output: GPUBindGroupLayout };

  constructor(private readonly device: GPUDevice, cameraLayout: GPUBindGroupLayout) {
    const module = device.createShaderModule({ label: 'preprocess', code: `${WGSL_STRUCTS}\n${WGSL_SH_BASIS}\n${source}` });
    const C = GPUShaderStage.COMPUTE;
    const storage = (binding: number, type: GPUBufferBindingType) => ({ binding, visibility: C, buffer: { type } });
    this.layouts = {
      camera: cameraLayout,
      scene: device.createBindGroupLayout({
        label: 'scene',
        entries: [storage(0, 'read-only-storage'), storage(1, 'read-only-storage'), storage(2, 'read-only-storage')],
      }),
      output: device.createBindGroupLayout({
        label: 'preprocess output',
        entries: [storage(0, 'storage'), storage(1, 'storage'), storage(2, 'storage'), storage(3, 'storage')],
      }),
    };
    this.pipeline = device.createComputePipeline({
      label: 'preprocess',
      layout: device.createPipelineLayout({ label: 'preprocess', bindGroupLayouts: [this.layouts.camera, this.layouts.scene, this.layouts.output] }),
      compute: {
        module,
        entryPoint: 'preprocess',
        constants: { WORKGROUP_SIZE: PREPROCESS_WORKGROUP, LOW_PASS: REFERENCE.LOW_PASS, ALPHA_MIN: REFERENCE.ALPHA_MIN, SMALL_RADIUS: REFERENCE.SMALL_RADIUS, MAX_RADIUS: REFERENCE.MAX_RADIUS, FRUSTUM_CLAMP: REFERENCE.FRUSTUM_CLAMP,
          MODEL_INDEX_BITS, SH_DEGREE_SHIFT, ANTIALIASED_BIT },
      },
    });
    const argsLayout = device.createBindGroupLayout({ label: 'draw args', entries: [storage(1, 'read-only-storage'), storage(2, 'storage')] });
    this.argsPipeline = device.createComputePipeline({
      label: 'write draw args',
      layout: device.createPipelineLayout({ label: 'write draw args', bindGroupLayouts: [argsLayout] }),
      compute: { module, entryPoint: 'write_draw_args' },
    });
    this.visibleCount = device.createBuffer({ label: 'visible count', size: 16, usage: GPUBufferUsage.STORAGE | GPUBufferUsage.COPY_DST | GPUBufferUsage.COPY_SRC });
    this.drawArgs = device.createBuffer({ label: 'draw args', size: 16, usage: GPUBufferUsage.STORAGE | GPUBufferUsage.INDIRECT });
    this.argsGroup = device.createBindGroup({
      label: 'draw args',
      layout: argsLayout,
      entries: [{ binding: 1, resource: { buffer: this.visibleCount } }, { binding: 2, resource: { buffer: this.drawArgs } }],
    });
  }

  /** (Re)bind the outputs: Projected structs for `capacity` Gaussians, and the sort's key / value buffers. */
  bindOutputs(capacity: number, keys: GPUBuffer, values: GPUBuffer): void {
    this.projected?.destroy();
    this.projected = this.device.createBuffer({ label: 'projected', size: Math.max(1, capacity) * PROJECTED.size, usage: GPUBufferUsage.STORAGE | GPUBufferUsage.COPY_SRC });
    this.outputGroup = this.device.createBindGroup({
      label: 'preprocess output',
      layout: this.layouts.output,
      entries: [
        { binding: 0, resource: { buffer: this.projected } },
        { binding: 1, resource: { buffer: keys } },
        { binding: 2, resource: { buffer: values } },
        { binding: 3, resource: { buffer: this.visibleCount } },
      ],
    });
  }

  encode(encoder: GPUCommandEncoder, camera: GPUBindGroup, scene: GPUBindGroup, splatCount: number, timestampWrites?: GPUComputePassTimestampWrites): void {
    if (!this.outputGroup) throw new Error('preprocess outputs are not bound');
    encoder.clearBuffer(this.visibleCount);
    const pass = encoder.beginComputePass({ label: 'preprocess', timestampWrites });
    pass.setPipeline(this.pipeline);
    pass.setBindGroup(0, camera);
    pass.setBindGroup(1, scene);
    pass.setBindGroup(2, this.outputGroup);
    const groups = Math.ceil(splatCount / PREPROCESS_WORKGROUP);
    if (groups > 0) pass.dispatchWorkgroups(Math.min(groups, MAX_GROUPS_X), Math.ceil(groups / MAX_GROUPS_X));
    pass.end();
    // its own pass: the count is writable storage above and read-only here
    const args = encoder.beginComputePass({ label: 'write draw args' });
    args.setPipeline(this.argsPipeline);
    args.setBindGroup(0, this.argsGroup);
    args.dispatchWorkgroups(1);
    args.end();
  }

  destroy(): void {
    this.projected?.destroy();
    this.visibleCount.destroy();
    this.drawArgs.destroy();
  }
}
