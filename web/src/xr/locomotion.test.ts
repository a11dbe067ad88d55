import { describe, expect, it } from 'vitest';
import { isWalkable, walkableGrid } from '../camera/walk';
import { Locomotion } from './locomotion';

/** 1 m x 1 m of 0.1 m cells, x in [-0.5, 0.5), z in [-0.5, 0.5), all walkable */
function square() {
  const bytes = new Uint8Array(Math.ceil(100 / 8));
  for (let k = 0; k < 100; k++) bytes[k >> 3] |= 0x80 >> (k & 7);
  return walkableGrid({ plane_y: -1.6, cell: 0.1, origin: [-0.5, -0.5], size: [10, 10], cells: btoa(String.fromCharCode(...bytes)), outline: [], area_m2: 1, camera_height: 1.6, source: 'estimated' });
}

describe('thumbstick locomotion inside the walkable region', () => {
  it('moves freely without a region, and stops the head at the boundary with one', () => {
    const free = new Locomotion();
    const rig = { position: [0, -1.6, 0] as [number, number, number], yaw: 0 };
    const head: [number, number, number] = [0, 0, 0]; // head 1.6 m above the rig's floor
    let r = rig;
    for (let i = 0; i < 20; i++) r = free.step(r, { move: [0, -1], turn: 0 }, 0, [r.position[0], r.position[1] + 1.6, r.position[2]], 0.1);
    expect(r.position[2]).toBeLessThan(-2.5); // 20 x 0.1 s x 1.5 m/s ahead (-Z)
    const walk = new Locomotion();
    walk.walkable = square();
    r = rig;
    for (let i = 0; i < 20; i++) r = walk.step(r, { move: [0.3, -1], turn: 0 }, 0, [r.position[0], r.position[1] + 1.6, r.position[2]], 0.1);
    const [hx, , hz] = [r.position[0] + head[0], 0, r.position[2] + head[2]];
    expect(isWalkable(walk.walkable, hx, hz)).toBe(true);
    expect(hz).toBeLessThan(-0.45); // reached the far edge ...
    expect(hx).toBeGreaterThan(0.3); // ... and slid sideways along it
    expect(r.position[1]).toBeCloseTo(-1.6, 9); // the floor stays where it was
  });
});
