/**
 * SPZ reader: versions 2 and 3 (one gzip stream, inflated by the browser's
 * DecompressionStream) and 4 (plaintext header, TOC, zstd streams via fzstd).
 * Byte tables and mappings: shared-formats/SPEC.md "SPZ". SPZ is RUB, as the
 * viewer's world is: no axis change.
 */
import { decompress as unzstd } from 'fzstd';
import { FormatError } from './errors';
import { SH_C0, allocSplats, shRestCount, type SplatData } from './splats';

export const SPZ_MAGIC = 0x5053474e; // "NGSP"
export const HEADER_SIZE_V3 = 16;
export const HEADER_SIZE_V4 = 32;
export const TOC_ENTRY_SIZE = 16;
const FLAG_ANTIALIASED = 0x1;
const FLAG_EXTENSIONS = 0x2;
const COLOR_SCALE = 0.15;
const SQRT1_2 = Math.SQRT1_2;
const ROT_MAG_MAX = (1 << 9) - 1;
/** Deflate and zstd cannot expand beyond ~1032:1; a header claiming more is lying. */
const MAX_COMPRESSION_RATIO = 1100;
export const DEFAULT_MAX_POINTS = 1 << 26;
const BLOCK_NAMES = ['positions', 'alphas', 'colors', 'scales', 'rotations', 'sh'] as const;

export interface SpzInfo {
  version: number;
  count: number;
  shDegree: number;
  fractionalBits: number;
  flags: number;
}

export interface SpzOptions {
  maxPoints?: number;
}

/** Uncompressed byte size of each attribute block, in file order. */
export function streamSizes(count: number, shDegree: number, version: number): number[] {
  const sizes = [count * 9, count, count * 3, count * 3, count * (version === 2 ? 3 : 4)];
  if (shDegree > 0) sizes.push(count * shRestCount(shDegree) * 3);
  return sizes;
}

function fail(field: string, message: string): never {
  throw new FormatError('spz', field, message);
}

function checkCommon(version: number, count: number, shDegree: number, bits: number, maxPoints: number): void {
  if (version !== 2 && version !== 3 && version !== 4) fail('header.version', `unsupported version ${version} (readable: 2, 3, 4)`);
  if (count > maxPoints) fail('header.numPoints', `${count} splats exceeds the limit of ${maxPoints}`);
  if (shDegree > 4) fail('header.shDegree', `${shDegree} is not an SH degree 0..4`);
  if (shDegree > 3) fail('header.shDegree', 'SH degree 4 is valid SPZ but Strata stores at most degree 3');
  if (bits > 23) fail('header.fractionalBits', `${bits} is more than 23`);
}

function blockAt(offset: number, sizes: number[]): string {
  for (let i = 0; i < sizes.length; i++) {
    if (offset < sizes[i]) return BLOCK_NAMES[i];
    offset -= sizes[i];
  }
  return 'sh';
}

export async function decodeSpz(data: Uint8Array, options: SpzOptions = {}): Promise<{ splats: SplatData; info: SpzInfo }> {
  const maxPoints = options.maxPoints ?? DEFAULT_MAX_POINTS;
  if (data.length >= 2 && data[0] === 0x1f && data[1] === 0x8b) return decodeGzip(data, maxPoints);
  if (data.length >= 4 && new DataView(data.buffer, data.byteOffset, 4).getUint32(0, true) === SPZ_MAGIC) {
    return decodeV4(data, maxPoints);
  }
  fail('header.magic', 'not an SPZ file (neither a gzip stream nor an NGSP header)');
}

/**
 * Inflate only as many bytes as the header says the payload has: the 16-byte
 * header first, then exactly `need` bytes (trailing extension records are not
 * read), so a forged header or a gzip bomb cannot make us allocate more.
 */
async function decodeGzip(data: Uint8Array, maxPoints: number): Promise<{ splats: SplatData; info: SpzInfo }> {
  const input = new Blob([data as BlobPart]).stream().pipeThrough(new DecompressionStream('gzip'));
  const reader = input.getReader();
  let head = new Uint8Array(HEADER_SIZE_V3);
  let raw: Uint8Array | null = null;
  let filled = 0;
  let need = HEADER_SIZE_V3;
  let sizes: number[] = [];
  let header: SpzInfo | null = null;
  try {
    for (;;) {
      let chunk: ReadableStreamReadResult<Uint8Array>;
      try {
        chunk = await reader.read();
      } catch (err) {
        if (header === null) fail('gzip', `corrupt gzip stream (${(err as Error).message})`);
        fail(blockAt(filled - HEADER_SIZE_V3, sizes), `truncated or corrupt gzip stream after ${filled} of ${need} bytes`);
      }
      if (chunk.done) break;
      let bytes = chunk.value;
      while (bytes.length > 0 && filled < need) {
        const target = raw ?? head;
        const n = Math.min(bytes.length, need - filled);
        target.set(bytes.subarray(0, n), filled);
        filled += n;
        bytes = bytes.subarray(n);
        if (header === null && filled === HEADER_SIZE_V3) {
          header = parseV3Header(head, data.length, maxPoints);
          sizes = streamSizes(header.count, header.shDegree, header.version);
          need = HEADER_SIZE_V3 + sizes.reduce((a, b) => a + b, 0);
          raw = new Uint8Array(need);
          raw.set(head);
        }
      }
      if (header !== null && filled >= need) break;
    }
  } finally {
    await reader.cancel().catch(() => undefined);
  }
  if (header === null) fail('header', `stream ends after ${filled} of 16 header bytes`);
  if (filled < need) fail(blockAt(filled - HEADER_SIZE_V3, sizes), `truncated: ${need} bytes expected, stream holds ${filled}`);
  const blocks: Uint8Array[] = [];
  let offset = HEADER_SIZE_V3;
  for (const size of sizes) {
    blocks.push(raw!.subarray(offset, offset + size));
    offset += size;
  }
  return { splats: unpack(blocks, header), info: header };
}

/** Bytes 4..14, laid out alike in every version's header. */
function commonHeader(view: DataView): SpzInfo {
  return {
    version: view.getUint32(4, true),
    count: view.getUint32(8, true),
    shDegree: view.getUint8(12),
    fractionalBits: view.getUint8(13),
    flags: view.getUint8(14),
  };
}

function parseV3Header(head: Uint8Array, compressedLength: number, maxPoints: number): SpzInfo {
  const view = new DataView(head.buffer, head.byteOffset, HEADER_SIZE_V3);
  const magic = view.getUint32(0, true);
  if (magic !== SPZ_MAGIC) fail('header.magic', `0x${magic.toString(16).padStart(8, '0')} is not NGSP (0x${SPZ_MAGIC.toString(16)})`);
  const info = commonHeader(view);
  if (info.version === 4) fail('header.version', 'version 4 is not gzip-wrapped; this file is malformed');
  checkCommon(info.version, info.count, info.shDegree, info.fractionalBits, maxPoints);
  const need = HEADER_SIZE_V3 + streamSizes(info.count, info.shDegree, info.version).reduce((a, b) => a + b, 0);
  if (need > compressedLength * MAX_COMPRESSION_RATIO) {
    fail('header.numPoints', `${info.count} splats need ${need} bytes, more than ${compressedLength} compressed bytes can hold`);
  }
  return info;
}

function decodeV4(data: Uint8Array, maxPoints: number): { splats: SplatData; info: SpzInfo } {
  if (data.length < HEADER_SIZE_V4) fail('header', `file ends after ${data.length} of 32 header bytes`);
  const view = new DataView(data.buffer, data.byteOffset, data.byteLength);
  const info = commonHeader(view);
  const numStreams = view.getUint8(15);
  const tocOffset = view.getUint32(16, true);
  checkCommon(info.version, info.count, info.shDegree, info.fractionalBits, maxPoints);
  if (info.version !== 4) fail('header.version', `version ${info.version} must be gzip-wrapped`);
  const sizes = streamSizes(info.count, info.shDegree, 4);
  if (numStreams !== sizes.length) fail('header.numStreams', `${numStreams} streams, expected ${sizes.length}`);
  if (tocOffset < HEADER_SIZE_V4 || tocOffset + numStreams * TOC_ENTRY_SIZE > data.length) {
    fail('header.tocByteOffset', `${tocOffset} is outside the file`);
  }
  checkExtensions(view, info.flags, tocOffset);
  if (sizes.reduce((a, b) => a + b, 0) > data.length * MAX_COMPRESSION_RATIO) {
    fail('header.numPoints', `${info.count} splats cannot fit in ${data.length} bytes`);
  }
  let offset = tocOffset + numStreams * TOC_ENTRY_SIZE;
  const blocks: Uint8Array[] = [];
  for (let i = 0; i < sizes.length; i++) {
    const compressed = Number(view.getBigUint64(tocOffset + i * TOC_ENTRY_SIZE, true));
    const uncompressed = Number(view.getBigUint64(tocOffset + i * TOC_ENTRY_SIZE + 8, true));
    const name = BLOCK_NAMES[i];
    if (uncompressed !== sizes[i]) fail(`toc[${i}].uncompressedSize`, `${uncompressed} for ${name}, expected ${sizes[i]}`);
    if (compressed > data.length - offset) fail(`toc[${i}].compressedSize`, `${name} runs past the end of the file`);
    blocks.push(sizes[i] === 0 ? new Uint8Array(0) : unzstdBounded(data.subarray(offset, offset + compressed), sizes[i], name));
    offset += compressed;
  }
  return { splats: unpack(blocks, info), info };
}

/** Frame content size from a zstd frame header, or -1 when the frame does not state it. */
function zstdContentSize(frame: Uint8Array, name: string): number {
  if (frame.length < 6 || frame[0] !== 0x28 || frame[1] !== 0xb5 || frame[2] !== 0x2f || frame[3] !== 0xfd) {
    fail(name, 'corrupt zstd stream (no frame magic)');
  }
  const fhd = frame[4];
  const singleSegment = (fhd >> 5) & 1;
  const fcsFlag = fhd >> 6;
  const dictBytes = [0, 1, 2, 4][fhd & 3];
  const fcsBytes = fcsFlag === 0 ? singleSegment : 1 << fcsFlag;
  if (fcsBytes === 0) return -1;
  const at = 5 + (singleSegment ? 0 : 1) + dictBytes;
  if (at + fcsBytes > frame.length) fail(name, 'corrupt zstd stream (frame header cut short)');
  let size = 0;
  for (let i = fcsBytes - 1; i >= 0; i--) size = size * 256 + frame[at + i];
  return fcsBytes === 2 ? size + 256 : size;
}

/** Decode into a buffer of exactly `expected` bytes: a frame's size claim never drives allocation. */
function unzstdBounded(frame: Uint8Array, expected: number, name: string): Uint8Array {
  const declared = zstdContentSize(frame, name);
  if (declared >= 0 && declared !== expected) fail(name, `stream decodes to ${declared} bytes, expected ${expected}`);
  const out = new Uint8Array(expected);
  try {
    unzstd(frame, out);
  } catch (err) {
    fail(name, `corrupt zstd stream (${(err as Error).message})`);
  }
  return out;
}

function checkExtensions(view: DataView, flags: number, tocOffset: number): void {
  if (!(flags & FLAG_EXTENSIONS)) return;
  let offset = HEADER_SIZE_V4;
  while (offset < tocOffset) {
    if (offset + 8 > tocOffset) fail('extensions', `record header at byte ${offset} crosses the TOC`);
    const length = view.getUint32(offset + 4, true);
    offset += 8 + length;
    if (offset > tocOffset) fail('extensions', `record of ${length} bytes runs into the TOC`);
  }
}

function unpack(blocks: Uint8Array[], info: SpzInfo): SplatData {
  const { count, shDegree, version, fractionalBits } = info;
  const s = allocSplats(count, shDegree, (info.flags & FLAG_ANTIALIASED) !== 0);
  const [pos, alpha, color, scale, rot] = blocks;
  const step = 1 / (1 << fractionalBits);
  for (let i = 0; i < count * 3; i++) {
    let fixed = pos[i * 3] | (pos[i * 3 + 1] << 8) | (pos[i * 3 + 2] << 16);
    if (fixed & 0x800000) fixed -= 1 << 24;
    s.positions[i] = fixed * step;
    s.colors[i] = 0.5 + SH_C0 * ((color[i] / 255 - 0.5) / COLOR_SCALE);
    s.scales[i] = Math.exp(scale[i] / 16 - 10);
  }
  for (let i = 0; i < count; i++) s.alphas[i] = alpha[i] / 255;
  if (version === 2) unpackRotationsXYZ(rot, s.rotations, count);
  else unpackRotationsSmallestThree(rot, s.rotations, count);
  if (shDegree > 0) {
    const sh = blocks[5];
    for (let i = 0; i < sh.length; i++) s.sh[i] = (sh[i] - 128) / 128;
  }
  return s;
}

function unpackRotationsXYZ(rot: Uint8Array, out: Float32Array, count: number): void {
  for (let i = 0; i < count; i++) {
    const x = rot[i * 3] / 127.5 - 1;
    const y = rot[i * 3 + 1] / 127.5 - 1;
    const z = rot[i * 3 + 2] / 127.5 - 1;
    out.set([x, y, z, Math.sqrt(Math.max(0, 1 - x * x - y * y - z * z))], i * 4);
  }
}

function unpackRotationsSmallestThree(rot: Uint8Array, out: Float32Array, count: number): void {
  const q = [0, 0, 0, 0];
  for (let i = 0; i < count; i++) {
    let packed = (rot[i * 4] | (rot[i * 4 + 1] << 8) | (rot[i * 4 + 2] << 16) | (rot[i * 4 + 3] << 24)) >>> 0;
    const largest = packed >>> 30;
    let sumSq = 0;
    for (let c = 3; c >= 0; c--) {
      if (c === largest) continue;
      const mag = packed & ROT_MAG_MAX;
      const negative = (packed >>> 9) & 1;
      packed >>>= 10;
      q[c] = ((negative ? -SQRT1_2 : SQRT1_2) * mag) / ROT_MAG_MAX;
      sumSq += q[c] * q[c];
    }
    q[largest] = Math.sqrt(Math.max(0, 1 - sumSq));
    out.set(q, i * 4);
  }
}
