/**
 * Run the GPU sort once on given keys and read the result back: for the in-browser test that compares
 * it with radixSortReference (e2e/tests/viewer.e2e.test.ts), never for rendering.
 */
import { GpuRadixSort } from './radix-sort';

export async function sortOnGpu(device: GPUDevice, keys: Uint32Array<ArrayBuffer>): Promise<{ keys: Uint32Array; values: Uint32Array }> {
  const n = keys.length;
  const count = device.createBuffer({ label: 'sort-check count', size: 4, usage: GPUBufferUsage.STORAGE | GPUBufferUsage.COPY_DST });
  device.queue.writeBuffer(count, 0, new Uint32Array([n]));
  const sort = new GpuRadixSort(device, n, count);
  device.queue.writeBuffer(sort.keys, 0, keys);
  device.queue.writeBuffer(sort.values, 0, Uint32Array.from({ length: n }, (_, i) => i));
  const bytes = Math.max(4, n * 4);
  const read = (label: string) => device.createBuffer({ label: `sort-check ${label}`, size: bytes, usage: GPUBufferUsage.MAP_READ | GPUBufferUsage.COPY_DST });
  const outKeys = read('keys');
  const outValues = read('values');
  const encoder = device.createCommandEncoder({ label: 'sort-check' });
  sort.encode(encoder);
  encoder.copyBufferToBuffer(sort.keys, 0, outKeys, 0, bytes);
  encoder.copyBufferToBuffer(sort.values, 0, outValues, 0, bytes);
  device.queue.submit([encoder.finish()]);
  await Promise.all([outKeys.mapAsync(GPUMapMode.READ), outValues.mapAsync(GPUMapMode.READ)]);
  const result = { keys: new Uint32Array(outKeys.getMappedRange()).slice(0, n), values: new Uint32Array(outValues.getMappedRange()).slice(0, n) };
  for (const b of [outKeys, outValues, count]) b.destroy();
  sort.destroy();
  return result;
}

export interface SortCheck {
  n: number;
  mismatches: number;
  firstMismatch: number;
  sortedAscending: boolean;
  gpuMs: number;
  cpuMs: number;
}

/**
 * GPU sort against the CPU reference on `n` pseudo-random keys (many duplicates, so stability shows):
 * both the keys and the carried values must agree element for element.
 */
export async function checkGpuSort(device: GPUDevice, n: number, seed: number): Promise<SortCheck> {
  const { radixSortReference } = await import('./radix-sort-reference');
  let s = seed >>> 0;
  const rand = () => (s = (Math.imul(s, 1664525) + 1013904223) >>> 0);
  const keys = new Uint32Array(n);
  for (let i = 0; i < n; i++) keys[i] = i % 4 === 0 ? rand() : rand() & 0x00ff0f03;
  const t0 = performance.now();
  const gpu = await sortOnGpu(device, keys);
  const t1 = performance.now();
  const cpu = radixSortReference(keys, Uint32Array.from({ length: n }, (_, i) => i));
  const t2 = performance.now();
  let mismatches = 0;
  let firstMismatch = -1;
  let sortedAscending = true;
  for (let i = 0; i < n; i++) {
    if (gpu.keys[i] !== cpu.keys[i] || gpu.values[i] !== cpu.values[i]) {
      mismatches++;
      if (firstMismatch < 0) firstMismatch = i;
    }
    if (i > 0 && gpu.keys[i - 1] > gpu.keys[i]) sortedAscending = false;
  }
  return { n, mismatches, firstMismatch, sortedAscending, gpuMs: t1 - t0, cpuMs: t2 - t1 };
}
