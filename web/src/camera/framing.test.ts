import { describe, expect, it } from 'vitest';
import { bulkBounds, framingPose } from './framing';

const cloud = (n: number, centre: number[], half: number) => {
  const p = new Float32Array(n * 3);
  for (let i = 0; i < n; i++) for (let a = 0; a < 3; a++) p[i * 3 + a] = centre[a] + half * (((i * (a + 3) * 7919) % 1000) / 500 - 1);
  return p;
};

describe('framing a loose file', () => {
  it('keeps the origin for a capture seen from inside', () => {
    expect(framingPose(cloud(5000, [0.2, 0, -0.3], 5), 5000).position).toEqual([0, 0, 0]);
  });

  it('stands back on +Z of an object-like cloud, far enough to see it whole', () => {
    const p = cloud(5000, [10, 2, -4], 1);
    const pose = framingPose(p, 5000, 60);
    expect(pose.position[0]).toBeCloseTo(10, 1);
    expect(pose.position[1]).toBeCloseTo(2, 1);
    expect([pose.yaw, pose.pitch, pose.fovY]).toEqual([0, 0, 60]);
    // every corner of the bulk box is in front and within the 30 degree half-angle (looking down -Z)
    const { lo, hi } = bulkBounds(p, 5000)!;
    for (const x of [lo[0], hi[0]]) for (const y of [lo[1], hi[1]]) for (const z of [lo[2], hi[2]]) {
      const depth = pose.position[2] - z;
      expect(depth).toBeGreaterThan(0);
      expect(Math.abs(x - pose.position[0]) / depth).toBeLessThan(Math.tan(Math.PI / 6));
      expect(Math.abs(y - pose.position[1]) / depth).toBeLessThan(Math.tan(Math.PI / 6));
    }
  });

  it('ignores a few far floaters', () => {
    const p = cloud(1000, [0, 0, -10], 1);
    p.set([1e4, 1e4, 1e4], 0);
    const box = bulkBounds(p, 1000)!;
    expect(Math.max(...box.hi)).toBeLessThan(10);
    expect(bulkBounds(new Float32Array(0), 0)).toBeNull();
  });
});
