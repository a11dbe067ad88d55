/**
 * scene.json "walkable" (shared-formats/SPEC.md, "scene.json"): a grid on the floor plane y = plane_y.
 * Cell (i, j) spans x0 + [i, i + 1) * cell, z0 + [j, j + 1) * cell; `cells` is base64 of the row-major
 * bits (bit j * nx + i, most significant bit of each byte first). Mirrors strata/bundle/walkable.py.
 */
import { FormatError } from './errors';

export interface WalkableEntry {
  plane_y: number;
  cell: number;
  origin: [number, number];
  size: [number, number];
  cells: string;
  outline: [number, number][][];
  area_m2: number;
  camera_height: number;
  source: 'estimated' | 'ground_truth' | 'edited';
  note?: string;
}

/** |plane_y + camera_height| allowed, metres (strata/bundle/walkable.py PLANE_TOLERANCE) */
export const PLANE_TOLERANCE = 1e-3;

function base64Bytes(text: string): Uint8Array {
  let binary: string;
  try {
    binary = atob(text);
  } catch (err) {
    throw new FormatError('scene.json', 'walkable.cells', `not base64 (${(err as Error).message})`);
  }
  const out = new Uint8Array(binary.length);
  for (let i = 0; i < binary.length; i++) out[i] = binary.charCodeAt(i);
  return out;
}

/** One byte per cell (1 walkable, 0 not), row-major [nz][nx]. */
export function unpackCells(text: string, nx: number, nz: number): Uint8Array {
  const raw = base64Bytes(text);
  const expected = Math.ceil((nx * nz) / 8);
  if (raw.length !== expected) throw new FormatError('scene.json', 'walkable.cells', `${raw.length} bytes, expected ${expected} for a ${nx} x ${nz} grid`);
  const cells = new Uint8Array(nx * nz);
  for (let k = 0; k < cells.length; k++) cells[k] = (raw[k >> 3] >> (7 - (k & 7))) & 1;
  return cells;
}

/** The rules beyond the schema, in the Python validator's order; returns the unpacked cells. */
export function checkWalkable(w: WalkableEntry): Uint8Array {
  const [nx, nz] = w.size;
  const cells = unpackCells(w.cells, nx, nz);
  if (Math.abs(w.plane_y + w.camera_height) > PLANE_TOLERANCE) {
    throw new FormatError('scene.json', 'walkable.plane_y', `${w.plane_y} is not -camera_height (${w.camera_height})`);
  }
  const i = Math.floor(-w.origin[0] / w.cell);
  const j = Math.floor(-w.origin[1] / w.cell);
  if (!(i >= 0 && i < nx && j >= 0 && j < nz)) throw new FormatError('scene.json', 'walkable.origin', 'the grid does not contain the capture point (x = 0, z = 0)');
  if (!cells[j * nx + i]) throw new FormatError('scene.json', 'walkable.cells', `the capture point's cell (${i}, ${j}) is not walkable`);
  return cells;
}
