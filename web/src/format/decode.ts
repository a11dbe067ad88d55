/** One entry point: sniff the format from magic bytes (or the `.splat` extension) and decode. */
import { decodeDotSplat } from './dot-splat';
import { FormatError } from './errors';
import { decodePly } from './ply';
import type { SplatData } from './splats';
import { SPZ_MAGIC, decodeSpz } from './spz';

export type SplatFormat = 'spz' | 'ply' | 'splat';

export function sniffFormat(data: Uint8Array, name = ''): SplatFormat {
  if (data.length >= 2 && data[0] === 0x1f && data[1] === 0x8b) return 'spz';
  if (data.length >= 4 && new DataView(data.buffer, data.byteOffset, 4).getUint32(0, true) === SPZ_MAGIC) return 'spz';
  if (data.length >= 3 && data[0] === 0x70 && data[1] === 0x6c && data[2] === 0x79) return 'ply';
  if (/\.splat(\?.*)?$/i.test(name)) return 'splat';
  throw new FormatError('file', 'format', `'${name || 'data'}' is not SPZ, PLY or .splat`);
}

export async function decodeSplatFile(data: Uint8Array, name = ''): Promise<SplatData> {
  const format = sniffFormat(data, name);
  if (format === 'spz') return (await decodeSpz(data)).splats;
  return format === 'ply' ? decodePly(data) : decodeDotSplat(data);
}
