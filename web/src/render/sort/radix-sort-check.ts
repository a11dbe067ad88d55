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
