import { describe, expect, it } from 'vitest';
import { projectionMatrix, viewMatrix, type CameraPose } from '../../camera/camera';
import { cameraCentre, viewFromPose, viewFromProjection } from './gl-view';

/** A GL (z in [-1, 1]) off-axis frustum from its near-plane extents, column-major (glFrustum). */
function frustum(l: number, r: number, b: number, t: number, n: number, f: number): Float32Array {
  const m = new Float32Array(16);
  m[0] = (2 * n) / (r - l);
  m[5] = (2 * n) / (t - b);
  m[8] = (r + l) / (r - l);
  m[9] = (t + b) / (t - b);
  m[10] = -(f + n) / (f - n);
  m[11] = -1;
  m[14] = (-2 * f * n) / (f - n);
  return m;
}

/** Pixel (top-left origin) of camera point p through projection P and a viewport of w x h. */
function project(P: Float32Array, p: [number, number, number], w: number, h: number): [number, number] {
  const x = P[0] * p[0] + P[8] * p[2];
  const y = P[5] * p[1] + P[9] * p[2];
  const cw = -p[2];
  return [((x / cw + 1) / 2) * w, ((1 - y / cw) / 2) * h];
}

describe('WebGL2 views', () => {
  const pose: CameraPose = { position: [1, 2, 3], yaw: 30, pitch: -10, fovY: 70 };

  it("a symmetric XR projection gives the desktop camera's intrinsics", () => {
    const fromPose = viewFromPose(pose, 320, 200);
    const fromXr = viewFromProjection(viewMatrix(pose), projectionMatrix(70, 320 / 200, 0.1, 100), { x: 0, y: 0, width: 320, height: 200 });
    for (const k of ['fx', 'fy', 'cx', 'cy'] as const) expect(fromXr[k]).toBeCloseTo(fromPose[k], 3);
    fromXr.position.forEach((v, i) => expect(v).toBeCloseTo(pose.position[i], 5));
  });

  it('an asymmetric (headset) frustum: the pinhole maps camera points to the same pixels the matrix does', () => {
    const P = frustum(-0.09, 0.05, -0.06, 0.08, 0.1, 100);
    const v = viewFromProjection(new Float32Array([1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]), P, { x: 640, y: 0, width: 640, height: 720 });
    for (const p of [[0.3, -0.2, -2], [-1, 0.5, -4], [0, 0, -1]] as [number, number, number][]) {
      const [px, py] = project(P, p, 640, 720);
      expect(v.cx + (v.fx * p[0]) / -p[2]).toBeCloseTo(px, 3);
      expect(v.cy - (v.fy * p[1]) / -p[2]).toBeCloseTo(py, 3);
    }
    expect([v.x, v.y, v.width, v.height]).toEqual([640, 0, 640, 720]);
    expect(v.cx).not.toBeCloseTo(320, 0);
  });

  it('the camera centre of a view matrix', () => {
    cameraCentre(viewMatrix(pose)).forEach((c, i) => expect(c).toBeCloseTo(pose.position[i], 5));
  });
});
