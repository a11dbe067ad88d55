/**
 * The WebGPU splat store's compaction (compact.wgsl): the live ranges of `source` packed into `target`
 * with their SH indices rebased, in one dispatch; the SH floats move by buffer copies. The plan and
 * the CPU reference are render/compaction.ts. Owns its pipeline only (buffers are per call).
 */
import { NO_SH } from '../gpu-layout';
import { SH_BASE_WORD, SPLAT_WORDS, type CompactionPlan } from '../compaction';
import source from './compact.wgsl?raw';

export const COMPACT_WORKGROUP = 256;
const MAX_GROUPS_X = 65535;
const MOVE_WORDS = 4;

export class CompactPass {
  private readonly pipeline: GPUComputePipeline;

  constructor(private readonly device: GPUDevice) {
    const module = device.createShaderModule({ label: 'compact', code: source });
    this.pipeline = device.createComputePipeline({
      label: 'compact',
      layout: 'auto',
      compute: { module, entryPoint: 'compact', constants: { WORKGROUP_SIZE: COMPACT_WORKGROUP, SPLAT_WORDS, SH_BASE_WORD, NO_SH } },
    });
  }

  /** Encode: splats of `plan` from `splats` into `splatsOut`, SH floats from `sh` into `shOut`. */
  encode(encoder: GPUCommandEncoder, plan: CompactionPlan, splats: GPUBuffer, splatsOut: GPUBuffer, sh: GPUBuffer, shOut: GPUBuffer): GPUBuffer[] {
    const temporary: GPUBuffer[] = [];
    for (const m of plan.moves) {
      if (m.shLength > 0) encoder.copyBufferToBuffer(sh, m.shSrc * 4, shOut, m.shDst * 4, m.shLength * 4);
    }
    if (plan.count === 0) return temporary;
    const table = new Uint32Array(plan.moves.length * MOVE_WORDS);
    plan.moves.forEach((m, i) => table.set([m.src, m.dst, m.count, (m.shSrc - m.shDst) >>> 0], i * MOVE_WORDS));
    const moves = this.device.createBuffer({ label: 'compact moves', size: table.byteLength, usage: GPUBufferUsage.STORAGE | GPUBufferUsage.COPY_DST });
    const params = this.device.createBuffer({ label: 'compact params', size: 16, usage: GPUBufferUsage.UNIFORM | GPUBufferUsage.COPY_DST });
    const words = plan.count * SPLAT_WORDS;
    this.device.queue.writeBuffer(moves, 0, table);
    this.device.queue.writeBuffer(params, 0, new Uint32Array([words, plan.moves.length, 0, 0]));
    temporary.push(moves, params);
    const group = this.device.createBindGroup({
      label: 'compact',
      layout: this.pipeline.getBindGroupLayout(0),
      entries: [splats, splatsOut, moves, params].map((buffer, binding) => ({ binding, resource: { buffer } })),
    });
    const pass = encoder.beginComputePass({ label: 'compact' });
    pass.setPipeline(this.pipeline);
    pass.setBindGroup(0, group);
    pass.dispatchWorkgroups(Math.min(MAX_GROUPS_X, Math.ceil(words / COMPACT_WORKGROUP)));
    pass.end();
    return temporary;
  }
}
