/**
 * Walking inside the scene's walkable region (scene.json "walkable", decoded by format/walkable.ts):
 * the eye moves on the horizontal plane, stays over walkable cells (sliding along the boundary, one axis
 * at a time, rather than stopping dead), and keeps its height within [plane_y + EYE_MIN_ABOVE_FLOOR,
 * plane_y + camera_height + EYE_MAX_ABOVE_CAPTURE]. Pure functions, shared by the desktop walk mode and
 * the WebXR locomotion.
 */
import { checkWalkable, type WalkableEntry } from '../format/walkable';
import { cameraRotation, look, stepLength, type CameraPose, type MoveInput, type MoveSettings } from './camera';

/** metres above the floor the eye never goes below (crouching) */
export const EYE_MIN_ABOVE_FLOOR = 0.3;
/** metres above the capture camera's height the eye never goes above (under a ceiling) */
export const EYE_MAX_ABOVE_CAPTURE = 0.5;

export interface WalkableGrid {
  planeY: number;
  cameraHeight: number;
  cell: number;
  x0: number;
  z0: number;
  nx: number;
  nz: number;
  /** 1 per walkable cell, row-major [nz][nx] */
  cells: Uint8Array;
  outline: [number, number][][];
}

export function walkableGrid(entry: WalkableEntry): WalkableGrid {
  return {
    planeY: entry.plane_y, cameraHeight: entry.camera_height, cell: entry.cell, x0: entry.origin[0], z0: entry.origin[1],
    nx: entry.size[0], nz: entry.size[1], cells: checkWalkable(entry), outline: entry.outline,
  };
}

export function isWalkable(g: WalkableGrid, x: number, z: number): boolean {
  const i = Math.floor((x - g.x0) / g.cell);
  const j = Math.floor((z - g.z0) / g.cell);
  return i >= 0 && i < g.nx && j >= 0 && j < g.nz && g.cells[j * g.nx + i] === 1;
}

/** [lowest, highest] eye height (world y) a walker may have */
export function eyeBand(g: WalkableGrid): [number, number] {
  return [g.planeY + EYE_MIN_ABOVE_FLOOR, g.planeY + g.cameraHeight + EYE_MAX_ABOVE_CAPTURE];
}

/** The centre of the walkable cell nearest (x, z) (the capture point's cell always is one). */
export function nearestWalkable(g: WalkableGrid, x: number, z: number): [number, number] {
  if (isWalkable(g, x, z)) return [x, z];
  let best = Infinity;
  let out: [number, number] = [0, 0];
  for (let j = 0; j < g.nz; j++) {
    for (let i = 0; i < g.nx; i++) {
      if (!g.cells[j * g.nx + i]) continue;
      const cx = g.x0 + (i + 0.5) * g.cell, cz = g.z0 + (j + 0.5) * g.cell;
      const d = (cx - x) ** 2 + (cz - z) ** 2;
      if (d < best) {
        best = d;
        out = [cx, cz];
      }
    }
  }
  return out;
}

/**
 * Move from (x, z) towards (x + dx, z + dz) over walkable cells only: in sub-steps of a quarter cell (so
 * a thin blocked strip is never jumped), each taken whole when it lands on a walkable cell, else along
 * whichever single axis does (sliding along the boundary), else the walker stops there.
 */
export function slide(g: WalkableGrid, from: [number, number], delta: [number, number]): [number, number] {
  let [x, z] = from;
  if (!isWalkable(g, x, z)) return nearestWalkable(g, x + delta[0], z + delta[1]);
  const steps = Math.max(1, Math.ceil(Math.hypot(delta[0], delta[1]) / (g.cell / 4)));
  const sx = delta[0] / steps, sz = delta[1] / steps;
  for (let k = 0; k < steps; k++) {
    if (isWalkable(g, x + sx, z + sz)) {
      x += sx;
      z += sz;
      continue;
    }
    const alongX = sx !== 0 && isWalkable(g, x + sx, z);
    const alongZ = sz !== 0 && isWalkable(g, x, z + sz);
    if (alongX && (!alongZ || Math.abs(sx) >= Math.abs(sz))) x += sx;
    else if (alongZ) z += sz;
    else break;
  }
  return [x, z];
}

/** The eye position `next` constrained to the region, having come from `prev` (walkable or not). */
export function constrainEye(g: WalkableGrid, prev: [number, number, number], next: [number, number, number]): [number, number, number] {
  const [x, z] = slide(g, [prev[0], prev[2]], [next[0] - prev[0], next[2] - prev[2]]);
  const [lo, hi] = eyeBand(g);
  return [x, Math.min(hi, Math.max(lo, next[1])), z];
}

export type WalkInput = MoveInput;
export type WalkSettings = MoveSettings;

/** One step of walking: looks like free flight, but moves on the horizontal plane and inside `grid` (null: anywhere). */
export function walkStep(pose: CameraPose, input: WalkInput, dt: number, settings: WalkSettings, grid: WalkableGrid | null): CameraPose {
  const { yaw, pitch } = look(pose, input, settings);
  const r = cameraRotation({ ...pose, yaw, pitch: 0 }); // the heading, whatever the pitch
  const right = [r[0], 0, r[6]];
  const forward = [-r[2], 0, -r[8]];
  const step = stepLength(input, dt, settings);
  const next: [number, number, number] = [
    pose.position[0] + step * (input.forward * forward[0] + input.right * right[0]),
    pose.position[1] + step * input.up,
    pose.position[2] + step * (input.forward * forward[2] + input.right * right[2]),
  ];
  const position = grid ? constrainEye(grid, pose.position, next) : next;
  return { position, yaw, pitch, fovY: pose.fovY };
}

/** Where walking starts from `pose`: over the nearest walkable cell, at the capture camera's eye height. */
export function enterWalk(pose: CameraPose, grid: WalkableGrid | null): CameraPose {
  if (!grid) return pose;
  const [x, z] = nearestWalkable(grid, pose.position[0], pose.position[2]);
  return { ...pose, position: [x, grid.planeY + grid.cameraHeight, z] };
}
