import { describe, expect, it } from 'vitest';
import type { CameraPose } from '../camera/camera';
import { transformMatrix, type Transform } from '../scene/scene';
import { MAX_DRAG_DISTANCE, PlaneDrag, rayPlane, rotateAbout, screenPlane, toWorld, wallPlaneFor, WALL_SNAP_DISTANCE } from './drag';
import { pixelRay } from './picking';
import { dot, quatAxisAngle, type Vec3 } from './vec';

const apply = (m: Float32Array, p: Vec3): Vec3 => [0, 1, 2].map((r) => m[r] * p[0] + m[4 + r] * p[1] + m[8 + r] * p[2] + m[12 + r]) as Vec3;
const close = (a: readonly number[], b: readonly number[], digits = 9) => a.forEach((v, i) => expect(v).toBeCloseTo(b[i], digits));

const floor = { normal: [0, 1, 0] as Vec3, offset: -1.6 };
const wall = { normal: [Math.SQRT1_2, 0, Math.SQRT1_2] as Vec3, offset: -3 }; // a wall at 45 degrees
const start: Transform = { translation: [0.4, -1.6, -3], rotation: quatAxisAngle([0, 1, 0], 0.4), scale: 1.3 };

describe('rayPlane', () => {
  it('meets the plane in front, not behind or parallel', () => {
    expect(rayPlane({ origin: [0, 0, 0], dir: [0, -1, 0] }, floor)).toBeCloseTo(1.6, 12);
    expect(rayPlane({ origin: [0, 0, 0], dir: [0, 1, 0] }, floor)).toBeNull();
    expect(rayPlane({ origin: [0, 0, 0], dir: [1, 0, 0] }, floor)).toBeNull();
  });
});

describe('PlaneDrag', () => {
  const pose: CameraPose = { position: [0, 0, 0], yaw: 5, pitch: -20, fovY: 60 };
  it.each([['floor', floor], ['wall', wall]])('keeps a %s object on its support plane and the grabbed point under the cursor', (_name, plane) => {
    // the grab: where the ray through pixel (140, 130) meets a plane parallel to the support plane
    const ray0 = pixelRay(pose, 140, 130, 320, 240);
    const grabT = rayPlane(ray0, { normal: plane.normal, offset: plane.offset + 0.3 })!;
    const grab = ray0.origin.map((o, a) => o + grabT * ray0.dir[a]) as Vec3;
    const s = { ...start, translation: [0, 1, 2].map((a) => start.translation[a] + (plane.offset - dot(plane.normal, start.translation)) * plane.normal[a]) as Vec3 };
    const drag = new PlaneDrag(s, grab, plane);
    // the grabbed point in the object's frame: it must stay under the cursor
    const inv = (p: Vec3) => {
      const m = transformMatrix(s);
      const d = [0, 1, 2].map((a) => p[a] - m[12 + a]);
      return [0, 1, 2].map((c) => (m[c * 4] * d[0] + m[c * 4 + 1] * d[1] + m[c * 4 + 2] * d[2]) / (s.scale * s.scale)) as Vec3;
    };
    const grabLocal = inv(grab);
    let moves = 0;
    for (const [x, y] of [[150, 120], [200, 180], [90, 150], [160, 100]]) {
      const ray = pixelRay(pose, x, y, 320, 240);
      const next = drag.move(ray);
      if (!next) continue;
      moves++;
      // still on the support plane, same rotation and scale
      expect(dot(plane.normal, next.translation)).toBeCloseTo(plane.offset, 9);
      expect(next.rotation).toEqual(s.rotation);
      expect(next.scale).toBe(s.scale);
      // the grabbed point moved with it, and lies on the new ray
      const moved = apply(transformMatrix(next), grabLocal);
      const rel = moved.map((v, a) => v - ray.origin[a]) as Vec3;
      const along = dot(rel, ray.dir);
      close(rel, ray.dir.map((d) => d * along), 6);
    }
    expect(moves).toBeGreaterThanOrEqual(3);
  });

  it('does not follow a ray that misses the plane or meets it near the horizon', () => {
    const drag = new PlaneDrag(start, [0.4, -1.6, -3], floor);
    expect(drag.move({ origin: [0, 0, 0], dir: [0, 1, 0] })).toBeNull();
    const grazing = Math.atan(1.6 / (MAX_DRAG_DISTANCE * 1.5));
    expect(drag.move({ origin: [0, 0, 0], dir: [0, -Math.sin(grazing), -Math.cos(grazing)] })).toBeNull();
    // the ray through the grab point gives back the start
    const d: Vec3 = [0.4, -1.6, -3];
    const n = Math.hypot(...d);
    close(drag.move({ origin: [0, 0, 0], dir: d.map((v) => v / n) as Vec3 })!.translation, start.translation);
  });

  it('a drag on the screen plane (no support plane) moves across the view only', () => {
    const plane = screenPlane([0, 0, -1], [0, 0, -4]);
    const drag = new PlaneDrag(start, [0, 0, -4], plane);
    const dir: Vec3 = [0.1, 0.05, -1];
    const n = Math.hypot(...dir);
    const next = drag.move({ origin: [0, 0, 0], dir: dir.map((v) => v / n) as Vec3 })!;
    close(next.translation, [start.translation[0] + 0.4, start.translation[1] + 0.2, start.translation[2]]);
  });
});

describe('rotateAbout', () => {
  it('turns the object about the normal through the pivot: the pivot stays, every point keeps its height above the plane', () => {
    const pivot = toWorld(start, [0.1, 0.3, -0.2]);
    const points: Vec3[] = [[0, 0, 0], [0.5, 0.2, -0.3], [-0.4, 0.9, 0.7]];
    for (const plane of [floor, wall]) {
      for (const angle of [0.3, -1.2, Math.PI]) {
        const next = rotateAbout(start, plane.normal, pivot, angle);
        close(toWorld(next, [0.1, 0.3, -0.2]), pivot);
        for (const p of points) {
          const before = toWorld(start, p);
          const after = toWorld(next, p);
          expect(dot(plane.normal, after)).toBeCloseTo(dot(plane.normal, before), 9);
          // the turn about the pivot: distances to the axis are kept, and the signed angle is `angle`
          const rel = (q: Vec3) => {
            const v = q.map((c, a) => c - pivot[a]) as Vec3;
            const h = dot(v, plane.normal);
            return v.map((c, a) => c - h * plane.normal[a]) as Vec3;
          };
          const a = rel(before);
          const b = rel(after);
          expect(Math.hypot(...b)).toBeCloseTo(Math.hypot(...a), 9);
          if (Math.hypot(...a) > 1e-6) {
            const cross: Vec3 = [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
            const r2 = dot(a, a);
            expect(dot(cross, plane.normal) / r2).toBeCloseTo(Math.sin(angle), 9);
            expect(dot(a, b) / r2).toBeCloseTo(Math.cos(angle), 9);
          }
        }
        expect(Math.hypot(...next.rotation)).toBeCloseTo(1, 12);
        expect(next.scale).toBe(start.scale);
      }
    }
  });
});

describe('wallPlaneFor', () => {
  const planes = [
    { kind: 'floor', normal: [0, 1, 0] as Vec3, offset: -1.2, extent: { min: [-3, -1.2, -7] as Vec3, max: [3, -1.2, -1] as Vec3 } },
    { kind: 'wall', normal: [0, 0, 1] as Vec3, offset: -7, extent: { min: [-3, -1.2, -7] as Vec3, max: [3, 2, -7] as Vec3 } },
    { kind: 'wall', normal: [1, 0, 0] as Vec3, offset: -3, extent: { min: [-3, -1.2, -7] as Vec3, max: [-3, 2, -1] as Vec3 } },
  ];
  it('finds the wall a picture hangs on (the nearest in front of it), not the floor, not a far wall', () => {
    expect(wallPlaneFor([1.3, 0.3, -6.97], planes)).toEqual({ normal: [0, 0, 1], offset: -7 });
    expect(wallPlaneFor([-2.95, 0.3, -6.85], planes)).toEqual({ normal: [1, 0, 0], offset: -3 }); // the corner: the nearer wall
    expect(wallPlaneFor([0, 0.3, -7 + WALL_SNAP_DISTANCE + 0.1], planes)).toBeNull();
    expect(wallPlaneFor([5, 0.3, -6.97], planes)).toBeNull(); // beside the wall's extent
    expect(wallPlaneFor([0, -1.1, -3], planes)).toBeNull();
  });
});
