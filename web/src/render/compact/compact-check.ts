/**
 * The WebGPU compaction against its CPU reference (render/compaction.ts), in the browser: files of mixed
 * SH degrees appended to a real SplatStore, some released, compact() run on the GPU, both buffers read
 * back and compared word for word with the reference applied to the same packed data. For the browser
 * test (e2e/tests/sync.e2e.test.ts), never for rendering.
 */
import { allocSplats, type SplatData } from '../../format/splats';
import { compactArrays, planCompaction, SPLAT_WORDS, type LiveRange } from '../compaction';
import { SPLAT, packSplats } from '../gpu-layout';
import { SplatStore } from '../splat-store';

export interface CompactCheck {
  files: number;
  released: number;
  splatsBefore: number;
  splatsAfter: number;
  shFloatsAfter: number;
  splatMismatches: number;
  shMismatches: number;
}

function randomFile(count: number, degree: number, seed: number): SplatData {
  let s = seed >>> 0;
  const r = () => ((s = (Math.imul(s, 1664525) + 1013904223) >>> 0) / 2 ** 32);
  const f = allocSplats(count, degree);
  for (const a of [f.positions, f.scales, f.rotations, f.colors, f.alphas, f.sh]) for (let i = 0; i < a.length; i++) a[i] = r();
  return f;
}

async function read(device: GPUDevice, buffer: GPUBuffer, bytes: number): Promise<ArrayBuffer> {
  const size = Math.max(4, Math.ceil(bytes / 4) * 4);
  const staging = device.createBuffer({ label: 'compact-check read', size, usage: GPUBufferUsage.MAP_READ | GPUBufferUsage.COPY_DST });
  const encoder = device.createCommandEncoder({ label: 'compact-check read' });
  encoder.copyBufferToBuffer(buffer, 0, staging, 0, size);
  device.queue.submit([encoder.finish()]);
  await staging.mapAsync(GPUMapMode.READ);
  const out = staging.getMappedRange().slice(0, bytes);
  staging.destroy();
  return out;
}

export async function checkGpuCompaction(device: GPUDevice, files: number, seed: number): Promise<CompactCheck> {
  const store = new SplatStore(device, Math.min(device.limits.maxStorageBufferBindingSize, device.limits.maxBufferSize));
  const cpuWords: number[] = [];
  const cpuSh: number[] = [];
  const ranges: LiveRange[] = [];
  for (let k = 0; k < files; k++) {
    const f = randomFile(50 + ((k * 37 + seed) % 200), (k + seed) % 4, seed * 1000 + k);
    store.setModel(k, new Float32Array([1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]), true);
    ranges.push(store.append(f, k) as LiveRange);
    cpuWords.push(...new Uint32Array(packSplats(f, k, cpuSh.length)));
    cpuSh.push(...f.sh);
  }
  const splatsBefore = store.count;
  const released = ranges.filter((_, k) => (k * 7 + seed) % 3 === 0);
  // the reference: the same packed data, compacted on the CPU by the plan the store will use
  const words = Uint32Array.from(cpuWords);
  const sh = Float32Array.from(cpuSh);
  const plan = planCompaction(ranges.filter((r) => !released.includes(r)).map((r) => ({ ...r })));
  compactArrays(words, sh, plan);
  for (const r of released) store.release(r);
  store.compact();
  const gotWords = new Uint32Array(await read(device, store.splats, store.count * SPLAT.size));
  const gotSh = new Float32Array(await read(device, store.sh, plan.shFloats * 4));
  let splatMismatches = 0;
  let shMismatches = 0;
  for (let i = 0; i < plan.count * SPLAT_WORDS; i++) if (gotWords[i] !== words[i]) splatMismatches++;
  for (let i = 0; i < plan.shFloats; i++) if (gotSh[i] !== sh[i]) shMismatches++;
  const result = { files, released: released.length, splatsBefore, splatsAfter: store.count, shFloatsAfter: plan.shFloats, splatMismatches, shMismatches };
  store.destroy();
  return result;
}
