/**
 * GPU radix sort of u32 (key, value) pairs, stable, 32 / RADIX_BITS passes. The element count lives
 * in a GPU buffer (`count[0]`, written by an earlier pass): tiles are dispatched indirectly, so no
 * count ever comes back to the CPU. The sorted pairs end in `keys` / `values` (the same buffers the
 * producer writes). Owns its buffers: call destroy().
 */
import source from './radix-sort.wgsl?raw';

export const RADIX_BITS = 8;
export const RADIX = 1 << RADIX_BITS;
export const PASSES = 32 / RADIX_BITS;
/** Elements per thread per tile; a tile is ROUNDS * RADIX elements. */
export const ROUNDS = 8;
export const TILE = ROUNDS * RADIX;
/** uniform buffer offsets must be multiples of this */
const UNIFORM_STRIDE = 256;

export class GpuRadixSort {
  readonly keys: GPUBuffer;
  readonly values: GPUBuffer;
  private readonly scratchKeys: GPUBuffer;
  private readonly scratchValues: GPUBuffer;
  private readonly tileHist: GPUBuffer;
  private readonly digitTotal: GPUBuffer;
  private readonly dispatchArgs: GPUBuffer;
  private readonly params: GPUBuffer;
  private readonly pipelines: { args: GPUComputePipeline; histogram: GPUComputePipeline; scan: GPUComputePipeline; scatter: GPUComputePipeline };
  private readonly passGroups: GPUBindGroup[];
  private readonly argsGroup: GPUBindGroup;

  /** `count` must hold the element count in its first u32 (STORAGE usage) when encode() runs. */
  constructor(
    private readonly device: GPUDevice,
    readonly capacity: number,
    count: GPUBuffer,
  ) {
    const n = Math.max(1, capacity);
    const storage = GPUBufferUsage.STORAGE | GPUBufferUsage.COPY_DST | GPUBufferUsage.COPY_SRC;
    const make = (label: string, size: number, usage = storage) => device.createBuffer({ label: `radix-sort ${label}`, size, usage });
    this.keys = make('keys', n * 4);
    this.values = make('values', n * 4);
    this.scratchKeys = make('scratch keys', n * 4);
    this.scratchValues = make('scratch values', n * 4);
    this.tileHist = make('tile histograms', Math.ceil(n / TILE) * RADIX * 4);
    this.digitTotal = make('digit totals', RADIX * 4);
    this.dispatchArgs = make('dispatch args', 16, GPUBufferUsage.STORAGE | GPUBufferUsage.INDIRECT);
    this.params = make('pass params', PASSES * UNIFORM_STRIDE, GPUBufferUsage.UNIFORM | GPUBufferUsage.COPY_DST);
    const shifts = new Uint32Array((PASSES * UNIFORM_STRIDE) / 4);
    for (let p = 0; p < PASSES; p++) shifts[(p * UNIFORM_STRIDE) / 4] = p * RADIX_BITS;
    device.queue.writeBuffer(this.params, 0, shifts);

    const module = device.createShaderModule({ label: 'radix-sort', code: source });
    const constants = { RADIX_BITS, ROUNDS };
    const S = GPUShaderStage.COMPUTE;
    const sortLayout = device.createBindGroupLayout({
      label: 'radix-sort pass',
      entries: [
        { binding: 0, visibility: S, buffer: { type: 'uniform' } },
        { binding: 1, visibility: S, buffer: { type: 'read-only-storage' } },
        { binding: 2, visibility: S, buffer: { type: 'read-only-storage' } },
        { binding: 3, visibility: S, buffer: { type: 'read-only-storage' } },
        { binding: 4, visibility: S, buffer: { type: 'storage' } },
        { binding: 5, visibility: S, buffer: { type: 'storage' } },
        { binding: 6, visibility: S, buffer: { type: 'storage' } },
        { binding: 7, visibility: S, buffer: { type: 'storage' } },
      ],
    });
    const argsLayout = device.createBindGroupLayout({
      label: 'radix-sort args',
      entries: [
        { binding: 1, visibility: S, buffer: { type: 'read-only-storage' } },
        { binding: 8, visibility: S, buffer: { type: 'storage' } },
      ],
    });
    const pipeline = (entryPoint: string, layout: GPUBindGroupLayout) =>
      device.createComputePipeline({
        label: `radix-sort ${entryPoint}`,
        layout: device.createPipelineLayout({ label: `radix-sort ${entryPoint}`, bindGroupLayouts: [layout] }),
        compute: { module, entryPoint, constants },
      });
    this.pipelines = {
      args: pipeline('write_args', argsLayout),
      histogram: pipeline('histogram', sortLayout),
      scan: pipeline('scan', sortLayout),
      scatter: pipeline('scatter', sortLayout),
    };
    this.argsGroup = device.createBindGroup({
      label: 'radix-sort args',
      layout: argsLayout,
      entries: [{ binding: 1, resource: { buffer: count } }, { binding: 8, resource: { buffer: this.dispatchArgs } }],
    });
    // even passes read the primary buffers, odd passes the scratch ones; PASSES is even, so the result lands in keys / values
    this.passGroups = Array.from({ length: PASSES }, (_, p) => {
      const [kIn, vIn, kOut, vOut] = p % 2 === 0
        ? [this.keys, this.values, this.scratchKeys, this.scratchValues]
        : [this.scratchKeys, this.scratchValues, this.keys, this.values];
      return device.createBindGroup({
        label: `radix-sort pass ${p}`,
        layout: sortLayout,
        entries: [
          { binding: 0, resource: { buffer: this.params, offset: p * UNIFORM_STRIDE, size: 4 } },
          { binding: 1, resource: { buffer: count } },
          { binding: 2, resource: { buffer: kIn } },
          { binding: 3, resource: { buffer: vIn } },
          { binding: 4, resource: { buffer: kOut } },
          { binding: 5, resource: { buffer: vOut } },
          { binding: 6, resource: { buffer: this.tileHist } },
          { binding: 7, resource: { buffer: this.digitTotal } },
        ],
      });
    });
    if (PASSES % 2 !== 0) throw new Error('an odd number of passes would leave the result in the scratch buffers');
  }

  /** Record the sort into `encoder` (outside any pass). */
  encode(encoder: GPUCommandEncoder, timestampWrites?: GPUComputePassTimestampWrites): void {
    const args = encoder.beginComputePass({ label: 'radix-sort args', timestampWrites: timestampWrites && { querySet: timestampWrites.querySet, beginningOfPassWriteIndex: timestampWrites.beginningOfPassWriteIndex } });
    args.setPipeline(this.pipelines.args);
    args.setBindGroup(0, this.argsGroup);
    args.dispatchWorkgroups(1);
    args.end();
    for (let p = 0; p < PASSES; p++) {
      encoder.clearBuffer(this.digitTotal);
      const last = p === PASSES - 1;
      const pass = encoder.beginComputePass({
        label: `radix-sort pass ${p}`,
        timestampWrites: last && timestampWrites ? { querySet: timestampWrites.querySet, endOfPassWriteIndex: timestampWrites.endOfPassWriteIndex } : undefined,
      });
      pass.setBindGroup(0, this.passGroups[p]);
      pass.setPipeline(this.pipelines.histogram);
      pass.dispatchWorkgroupsIndirect(this.dispatchArgs, 0);
      pass.setPipeline(this.pipelines.scan);
      pass.dispatchWorkgroups(1);
      pass.setPipeline(this.pipelines.scatter);
      pass.dispatchWorkgroupsIndirect(this.dispatchArgs, 0);
      pass.end();
    }
  }

  destroy(): void {
    for (const b of [this.keys, this.values, this.scratchKeys, this.scratchValues, this.tileHist, this.digitTotal, this.dispatchArgs, this.params]) b.destroy();
  }
}
