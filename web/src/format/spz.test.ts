import { gunzipSync, gzipSync } from 'node:zlib';
import { describe, expect, it } from 'vitest';
import { decodeSplatFile } from './decode';
import { FormatError } from './errors';
import { decodeSpz } from './spz';
import { loadVector, vectorStems } from './test-support';

const V3 = loadVector('spz_v3_sh3').data;
const V4 = loadVector('spz_v4_sh2_ext').data;
const V4PLAIN = loadVector('spz_v4_sh0').data;
const RAW3 = new Uint8Array(gunzipSync(V3));

function patch(bytes: Uint8Array, offset: number, width: 1 | 4 | 8, value: number): Uint8Array {
  const out = bytes.slice();
  const view = new DataView(out.buffer);
  if (width === 1) view.setUint8(offset, value);
  else if (width === 4) view.setUint32(offset, value, true);
  else view.setBigUint64(offset, BigInt(value), true);
  return out;
}
const gz = (raw: Uint8Array) => new Uint8Array(gzipSync(raw));

async function fieldOf(data: Uint8Array): Promise<string> {
  try {
    await decodeSpz(data);
  } catch (err) {
    if (err instanceof FormatError) return err.field;
    throw err;
  }
  return '(decoded)';
}

// V4 (spz_v4_sh2_ext) has extension records, so its TOC starts after them.
const V4_TOC = new DataView(V4.buffer, V4.byteOffset).getUint32(16, true);

describe('SPZ defensive parsing names the field', () => {
  it.each([
    ['empty', new Uint8Array(0), 'header.magic'],
    ['garbage', new TextEncoder().encode('GARBAGE GARBAGE'), 'header.magic'],
    ['wrong inner magic', gz(patch(RAW3, 0, 4, 0x12345678)), 'header.magic'],
    ['version 1', gz(patch(RAW3, 4, 4, 1)), 'header.version'],
    ['version 9', gz(patch(RAW3, 4, 4, 9)), 'header.version'],
    ['header cut', gz(RAW3.subarray(0, 10)), 'header'],
    ['payload cut in positions', gz(RAW3.subarray(0, 40)), 'positions'],
    ['payload cut in sh', gz(RAW3.subarray(0, RAW3.length - 5)), 'sh'],
    ['sh degree 7', gz(patch(RAW3, 12, 1, 7)), 'header.shDegree'],
    ['sh degree 4', gz(patch(RAW3, 12, 1, 4)), 'header.shDegree'],
    ['fractional bits 40', gz(patch(RAW3, 13, 1, 40)), 'header.fractionalBits'],
    ['v4 version 7', patch(V4, 4, 4, 7), 'header.version'],
    ['v4 stream count', patch(V4, 15, 1, 4), 'header.numStreams'],
    ['v4 toc offset', patch(V4, 16, 4, 1e6), 'header.tocByteOffset'],
    ['v4 toc size', patch(V4, V4_TOC + 8, 8, 12345), 'toc[0].uncompressedSize'],
    ['v4 compressed size', patch(V4, V4_TOC, 8, 1e9), 'toc[0].compressedSize'],
    ['v4 header cut', V4.subarray(0, 20), 'header'],
    ['v4 extension length', patch(V4, 32 + 4, 4, 1000), 'extensions'],
    ['v4 last stream cut', V4PLAIN.subarray(0, V4PLAIN.length - 3), 'toc[4].compressedSize'],
  ])('%s', async (_name, data, field) => {
    expect(await fieldOf(data)).toBe(field);
  });

  it('refuses an impossible point count before inflating', async () => {
    const forged = gz(patch(RAW3.subarray(0, 16), 8, 4, (1 << 26) - 1));
    const start = performance.now();
    await expect(decodeSpz(forged)).rejects.toThrow(/compressed bytes can hold/);
    expect(performance.now() - start).toBeLessThan(1000);
    await expect(decodeSpz(V3, { maxPoints: 2 })).rejects.toThrow(/limit/);
  });

  it('bounds a gzip bomb to the declared size', async () => {
    const raw = new Uint8Array(16 + 64 * 1024 * 1024);
    raw.set(patch(RAW3.subarray(0, 16), 8, 4, 1000).subarray(0, 16));
    raw[12] = 0; // SH degree 0
    const bomb = new Uint8Array(gzipSync(raw, { level: 9 }));
    expect(bomb.length).toBeLessThan(100_000);
    const { splats } = await decodeSpz(bomb);
    expect(splats.count).toBe(1000);
  });

  it('rejects a zstd frame whose declared size disagrees with the TOC', async () => {
    const out = V4PLAIN.slice();
    const first = 32 + 5 * 16; // positions frame: magic, FHD, (window), content size
    const fhd = out[first + 4];
    expect(fhd >> 6).toBeGreaterThanOrEqual(0);
    out[first + 5 + ((fhd >> 5) & 1 ? 0 : 1)] ^= 0x01;
    expect(await fieldOf(out)).toBe('positions');
  });
});

describe('fuzz: random mutations of every vector', () => {
  it('raise only FormatError, >= 10k cases', async () => {
    let seed = 1234;
    const rand = (n: number) => {
      seed = (Math.imul(seed, 1664525) + 1013904223) >>> 0;
      return seed % Math.max(n, 1);
    };
    const seeds: { name: string; data: Uint8Array; inner: boolean }[] = [];
    for (const stem of vectorStems()) {
      const { meta, data } = loadVector(stem);
      seeds.push({ name: meta.file, data, inner: false });
      if (data[0] === 0x1f && data[1] === 0x8b) seeds.push({ name: meta.file, data: new Uint8Array(gunzipSync(data)), inner: true });
    }
    const outcomes = { ok: 0, error: 0 };
    const deadline = performance.now() + 60_000;
    let cases = 0;
    for (; cases < 12_000 && performance.now() < deadline; cases++) {
      const { name, data, inner } = seeds[cases % seeds.length];
      let buf = Array.from(data);
      const edits = 1 + rand(5);
      for (let e = 0; e < edits; e++) {
        const pos = rand(buf.length);
        const kind = rand(4);
        if (kind === 0 && buf.length) buf[pos] = rand(256);
        else if (kind === 1) buf.splice(pos, 1 + rand(15));
        else if (kind === 2) buf.splice(pos, 0, ...Array.from({ length: 1 + rand(15) }, () => rand(256)));
        else if (buf.length >= 4) {
          const at = Math.min(pos, buf.length - 4);
          const v = (rand(65536) << 16) | rand(65536);
          buf = buf.map((b, i) => (i >= at && i < at + 4 ? (v >>> ((i - at) * 8)) & 0xff : b));
        }
      }
      let payload = new Uint8Array(buf);
      if (inner) payload = gz(payload);
      try {
        await decodeSplatFile(payload, name);
        outcomes.ok++;
      } catch (err) {
        if (!(err instanceof FormatError)) throw new Error(`case ${cases} (${name}): ${String(err)}`);
        outcomes.error++;
      }
    }
    expect(cases).toBeGreaterThanOrEqual(10_000);
    expect(outcomes.error).toBeGreaterThan(1000);
    expect(outcomes.ok).toBeGreaterThan(100);
  }, 120_000);
});
