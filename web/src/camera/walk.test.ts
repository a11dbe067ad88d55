import { readFileSync } from 'node:fs';
import { join } from 'node:path';
import { describe, expect, it } from 'vitest';
import { FormatError } from '../format/errors';
import { unpackCells, type WalkableEntry } from '../format/walkable';
import { REPO } from '../format/test-support';
import type { CameraPose } from './camera';
import { DEFAULT_FLY } from './fly-controls';
import { constrainEye, enterWalk, eyeBand, isWalkable, nearestWalkable, slide, walkStep, walkableGrid, type WalkableGrid } from './walk';

const example = (): WalkableEntry => JSON.parse(readFileSync(join(REPO, 'shared-formats', 'examples', 'scene.json'), 'utf8')).walkable;

function pack(rows: string[]): string {
  const bits = rows.join('');
  const bytes = new Uint8Array(Math.ceil(bits.length / 8));
  for (let k = 0; k < bits.length; k++) if (bits[k] === '1') bytes[k >> 3] |= 0x80 >> (k & 7);
  return btoa(String.fromCharCode(...bytes));
}

/** A 2 m x 2 m room of 0.1 m cells around the capture point: x, z in [-1, 1), walls all round. */
function room(): WalkableGrid {
  const rows: string[] = [];
  for (let j = 0; j < 20; j++) rows.push(Array.from({ length: 20 }, (_, i) => (i > 0 && i < 19 && j > 0 && j < 19 ? '1' : '0')).join(''));
  return walkableGrid({ plane_y: -1.6, cell: 0.1, origin: [-1, -1], size: [20, 20], cells: pack(rows), outline: [], area_m2: 3.24, camera_height: 1.6, source: 'estimated' });
}

describe('walkable grid decoding', () => {
  it('decodes the shared example: MSB first, row-major, the capture point walkable', () => {
    const g = walkableGrid(example());
    expect([g.nx, g.nz, g.cell]).toEqual([5, 4, 0.5]);
    expect(Array.from(g.cells).join('')).toBe('01110111111111101110');
    expect(isWalkable(g, 0, 0)).toBe(true);
    expect(isWalkable(g, -1.2, -0.9)).toBe(false); // corner cell (0, 0)
    expect(isWalkable(g, -1.2, -0.4)).toBe(true); // cell (0, 1)
    expect(isWalkable(g, 5, 0)).toBe(false); // off the grid
  });

  it('rejects a wrong byte count naming walkable.cells', () => {
    expect(() => unpackCells('AAAAAA==', 5, 4)).toThrow(FormatError);
    try {
      unpackCells('AAAAAA==', 5, 4);
    } catch (err) {
      expect((err as FormatError).field).toBe('walkable.cells');
    }
  });
});

describe('walking inside the region', () => {
  it('stops at the boundary: never leaves walkable cells, however far one pushes', () => {
    const g = room();
    const [x, z] = slide(g, [0, 0], [5, 0]);
    expect(isWalkable(g, x, z)).toBe(true);
    expect(x).toBeGreaterThan(0.85); // the last walkable column is [0.8, 0.9)
    expect(x).toBeLessThan(0.9);
    expect(z).toBe(0);
  });

  it('slides along a wall instead of stopping dead', () => {
    const g = room();
    // at the +x wall, pushing diagonally into it still moves along z
    const [x, z] = slide(g, [0.88, 0], [0.5, 0.5]);
    expect(x).toBeLessThan(0.9);
    expect(z).toBeCloseTo(0.5, 6); // the whole z part of the push
    expect(isWalkable(g, x, z)).toBe(true);
  });

  it('does not jump a one-cell wall in one big step', () => {
    // rows z in [-0.05, 0.05) walkable, [0.05, 0.15) blocked, [0.15, 0.25) walkable
    const rows = ['11111111', '00000000', '11111111'];
    const g = walkableGrid({ plane_y: -1.6, cell: 0.1, origin: [-0.4, -0.05], size: [8, 3], cells: pack(rows), outline: [], area_m2: 1.6, camera_height: 1.6, source: 'estimated' });
    expect(isWalkable(g, 0, 0.18)).toBe(true);
    const [, z] = slide(g, [0, 0], [0, 0.18]);
    expect(z).toBeLessThan(0.05);
  });

  it('keeps the eye height within the band above the floor and under the ceiling', () => {
    const g = room();
    const [lo, hi] = eyeBand(g);
    expect(lo).toBeCloseTo(-1.3, 9);
    expect(hi).toBeCloseTo(0.5, 9);
    expect(constrainEye(g, [0, 0, 0], [0, 3, 0])[1]).toBeCloseTo(0.5, 9);
    expect(constrainEye(g, [0, 0, 0], [0, -3, 0])[1]).toBeCloseTo(-1.3, 9);
  });

  it('walks on the heading whatever the pitch, and returns to the region from outside', () => {
    const g = room();
    const pose: CameraPose = { position: [0, 0, 0], yaw: 90, pitch: -60, fovY: 60 };
    const next = walkStep(pose, { forward: 1, right: 0, up: 0, fast: false, lookX: 0, lookY: 0 }, 0.2, DEFAULT_FLY, g);
    expect(next.position[0]).toBeCloseTo(0.2 * DEFAULT_FLY.speed, 6);
    expect(next.position[1]).toBe(0);
    expect(next.position[2]).toBeCloseTo(0, 9);
    const far = enterWalk({ ...pose, position: [7, 2, -3] }, g);
    expect(isWalkable(g, far.position[0], far.position[2])).toBe(true);
    expect(far.position[1]).toBeCloseTo(0, 9); // the capture eye height
    const [nx, nz] = nearestWalkable(g, 7, -3);
    expect(nx).toBeCloseTo(0.85, 9);
    expect(nz).toBeCloseTo(-0.85, 9);
  });
});
