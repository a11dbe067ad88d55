import { describe, expect, it } from 'vitest';
import type { CameraPose } from '../camera/camera';
import { boxSegments } from './highlight';

describe('boxSegments', () => {
  const box = { min: [-0.5, 0, -0.5] as [number, number, number], max: [0.5, 1, 0.5] as [number, number, number] };
  it('projects the 12 edges of the transformed box (a unit box 4 m ahead, seen from the front)', () => {
    const pose: CameraPose = { position: [0, 0.5, 0], yaw: 0, pitch: 0, fovY: 90 };
    const segs = boxSegments(pose, { translation: [0, 0, -4], rotation: [0, 0, 0, 1], scale: 1 }, box, 200, 200);
    expect(segs.length).toBe(12);
    // focal = 100 px; the front face (z = -3.5) spans +-0.5 m: +-100 * 0.5 / 3.5 px around the centre
    const xs = segs.flatMap((s) => [s[0], s[2]]);
    expect(Math.max(...xs)).toBeCloseTo(100 + (100 * 0.5) / 3.5, 9);
    expect(Math.min(...xs)).toBeCloseTo(100 - (100 * 0.5) / 3.5, 9);
    const ys = segs.flatMap((s) => [s[1], s[3]]);
    expect(Math.min(...ys)).toBeCloseTo(100 - (100 * 0.5) / 3.5, 9); // the top edge, 0.5 m above the eye
  });

  it('clips edges that cross the near plane and drops those wholly behind the camera', () => {
    const pose: CameraPose = { position: [0, 0.5, -4.2], yaw: 0, pitch: 0, fovY: 90 }; // inside the box
    const segs = boxSegments(pose, { translation: [0, 0, -4], rotation: [0, 0, 0, 1], scale: 1 }, box, 200, 200);
    expect(segs.length).toBe(8); // the 4 edges of the front face are behind; the 4 depth edges are clipped
    for (const s of segs) for (const v of s) expect(Number.isFinite(v)).toBe(true);
    expect(boxSegments({ ...pose, position: [0, 0.5, -10] }, { translation: [0, 0, -4], rotation: [0, 0, 0, 1], scale: 1 }, box, 200, 200)).toEqual([]);
  });
});
