/**
 * Binary little-endian PLY in the 3DGS layout -> SplatData (SPEC.md "PLY").
 * The file's frame is RDF; the result is RUB (y and z flipped, SH signs too).
 */
import { FormatError } from './errors';
import { SH_C0, allocSplats, flipYZ, shRestCount, type SplatData } from './splats';

export const MAX_HEADER_BYTES = 64 * 1024;
export const DEFAULT_MAX_POINTS = 1 << 26;

const TYPES: Record<string, [size: number, read: (v: DataView, o: number) => number]> = {};
for (const [names, size, read] of [
  [['char', 'int8'], 1, (v: DataView, o: number) => v.getInt8(o)],
  [['uchar', 'uint8'], 1, (v: DataView, o: number) => v.getUint8(o)],
  [['short', 'int16'], 2, (v: DataView, o: number) => v.getInt16(o, true)],
  [['ushort', 'uint16'], 2, (v: DataView, o: number) => v.getUint16(o, true)],
  [['int', 'int32'], 4, (v: DataView, o: number) => v.getInt32(o, true)],
  [['uint', 'uint32'], 4, (v: DataView, o: number) => v.getUint32(o, true)],
  [['float', 'float32'], 4, (v: DataView, o: number) => v.getFloat32(o, true)],
  [['double', 'float64'], 8, (v: DataView, o: number) => v.getFloat64(o, true)],
] as const) {
  for (const name of names) TYPES[name] = [size, read];
}

interface Property {
  name: string;
  offset: number;
  read: (v: DataView, o: number) => number;
}
interface Element {
  name: string;
  count: number;
  stride: number;
  props: Property[];
}

function fail(field: string, message: string): never {
  throw new FormatError('ply', field, message);
}

function findEndHeader(data: Uint8Array): number {
  const needle = [...'end_header'].map((c) => c.charCodeAt(0));
  const limit = Math.min(data.length, MAX_HEADER_BYTES);
  outer: for (let i = 0; i + needle.length <= limit; i++) {
    for (let j = 0; j < needle.length; j++) if (data[i + j] !== needle[j]) continue outer;
    return i;
  }
  return -1;
}

function parseHeader(data: Uint8Array): { elements: Element[]; body: number } {
  if (data.length < 3 || data[0] !== 0x70 || data[1] !== 0x6c || data[2] !== 0x79) fail('header.magic', "file does not start with 'ply'");
  const end = findEndHeader(data);
  if (end < 0) {
    if (data.length >= MAX_HEADER_BYTES) fail('header', `no end_header in the first ${MAX_HEADER_BYTES} bytes`);
    fail('header', 'truncated: no end_header');
  }
  const newline = data.indexOf(0x0a, end);
  if (newline < 0) fail('header', 'truncated after end_header');
  const head = data.subarray(0, end);
  if (head.some((b) => b > 0x7f)) fail('header', 'header is not ASCII');
  const lines = new TextDecoder('ascii').decode(head).split(/\r?\n/);
  const elements: Element[] = [];
  let format: string | null = null;
  lines.slice(1).forEach((line, i) => {
    const words = line.trim().split(/\s+/).filter(Boolean);
    if (words.length === 0 || words[0] === 'comment' || words[0] === 'obj_info') return;
    if (words[0] === 'format') {
      format = words[1] ?? '';
      if (format !== 'binary_little_endian') fail('header.format', `'${words.slice(1).join(' ')}' (only binary_little_endian)`);
    } else if (words[0] === 'element' && words.length === 3) {
      if (!/^\d+$/.test(words[2])) fail(`header.element.${words[1]}`, `count '${words[2]}' is not a number`);
      elements.push({ name: words[1], count: Number(words[2]), stride: 0, props: [] });
    } else if (words[0] === 'property' && words.length === 3 && elements.length > 0) {
      const type = TYPES[words[1]];
      if (!type) fail(`header.property.${words[2]}`, `unknown type '${words[1]}'`);
      const el = elements[elements.length - 1];
      if (el.props.some((p) => p.name === words[2])) fail(`header.property.${words[2]}`, 'declared twice');
      el.props.push({ name: words[2], offset: el.stride, read: type[1] });
      el.stride += type[0];
    } else if (words[0] === 'property' && words[1] === 'list') {
      fail(`header line ${i + 2}`, 'list properties are not supported');
    } else {
      fail(`header line ${i + 2}`, `cannot parse '${line.slice(0, 60)}'`);
    }
  });
  if (format === null) fail('header.format', 'missing format line');
  return { elements, body: newline + 1 };
}

const sigmoid = (x: number): number => 1 / (1 + Math.exp(-Math.max(-80, Math.min(80, x))));

export function decodePly(data: Uint8Array, maxPoints = DEFAULT_MAX_POINTS): SplatData {
  const { elements, body } = parseHeader(data);
  let offset = body;
  let vertex: Element | null = null;
  for (const el of elements) {
    if (el.name === 'vertex') {
      vertex = el;
      break;
    }
    offset += el.count * el.stride; // elements before the vertices are skipped
  }
  if (vertex === null) fail('header.element.vertex', 'no vertex element');
  const { count, stride } = vertex;
  if (count > maxPoints) fail('header.element.vertex', `${count} splats exceeds the limit of ${maxPoints}`);
  if (offset + count * stride > data.length) {
    fail('body', `truncated: ${count} vertices need ${count * stride} bytes, ${data.length - offset} left`);
  }
  const props = new Map(vertex.props.map((p) => [p.name, p]));
  const required = ['x', 'y', 'z', 'f_dc_0', 'f_dc_1', 'f_dc_2', 'opacity', 'scale_0', 'scale_1', 'scale_2', 'rot_0', 'rot_1', 'rot_2', 'rot_3'];
  for (const name of required) if (!props.has(name)) fail(`property.${name}`, 'missing (a 3DGS PLY needs it)');
  const rest = [...props.keys()].filter((n) => n.startsWith('f_rest_'));
  if (rest.some((n) => !/^\d+$/.test(n.slice(7)))) fail('property.f_rest', 'f_rest_ properties must be numbered');
  rest.sort((a, b) => Number(a.slice(7)) - Number(b.slice(7)));
  const k = rest.length / 3;
  const degree = [0, 1, 2, 3].find((d) => shRestCount(d) === k);
  if (degree === undefined || rest.some((n, i) => n !== `f_rest_${i}`)) fail('property.f_rest', `${rest.length} f_rest properties is no SH degree 0-3`);

  const view = new DataView(data.buffer, data.byteOffset, data.byteLength);
  const s = allocSplats(count, degree);
  const get = (name: string) => props.get(name)!;
  const col = (names: string[]) => names.map(get);
  const pos = col(['x', 'y', 'z']);
  const dc = col(['f_dc_0', 'f_dc_1', 'f_dc_2']);
  const sc = col(['scale_0', 'scale_1', 'scale_2']);
  const rot = col(['rot_1', 'rot_2', 'rot_3', 'rot_0']); // file wxyz -> xyzw
  const opacity = get('opacity');
  const restProps = rest.map(get);
  const value = (p: Property, row: number, what: string): number => {
    const v = p.read(view, offset + row * stride + p.offset);
    if (!Number.isFinite(v) && !(what === 'opacity' && !Number.isNaN(v))) fail(`property.${p.name}[${row}]`, 'value is NaN or infinite');
    return v;
  };
  for (let i = 0; i < count; i++) {
    for (let c = 0; c < 3; c++) {
      s.positions[i * 3 + c] = value(pos[c], i, 'position');
      s.colors[i * 3 + c] = 0.5 + SH_C0 * value(dc[c], i, 'dc');
      s.scales[i * 3 + c] = Math.exp(Math.max(-80, Math.min(80, value(sc[c], i, 'scale'))));
    }
    const q = rot.map((p) => value(p, i, 'rot'));
    const norm = Math.hypot(q[0], q[1], q[2], q[3]);
    if (norm < 1e-12) fail(`property.rot[${i}]`, 'quaternion is zero');
    for (let c = 0; c < 4; c++) s.rotations[i * 4 + c] = q[c] / norm;
    // opacity = logit(alpha): +/-inf is the alpha limit 1 / 0 (other writers emit it); NaN is rejected
    s.alphas[i] = sigmoid(value(opacity, i, 'opacity'));
    // f_rest is channel-major in the file ([3][K]); SplatData is coefficient-major ([K][3])
    for (let ch = 0; ch < 3; ch++) {
      for (let j = 0; j < k; j++) s.sh[(i * k + j) * 3 + ch] = value(restProps[ch * k + j], i, 'sh');
    }
  }
  return flipYZ(s);
}
