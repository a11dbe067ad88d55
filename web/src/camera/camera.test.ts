import { describe, expect, it } from 'vitest';
import { cameraRotation, cameraToWorld, formatCameraFragment, parseCameraFragment, projectionMatrix, toCameraFrame, viewMatrix, type CameraPose } from './camera';

const pose = (yaw: number, pitch: number, position: [number, number, number] = [0, 0, 0]): CameraPose => ({ position, yaw, pitch, fovY: 60 });
const forward = (p: CameraPose) => {
  const r = cameraRotation(p);
  return [-r[2], -r[5], -r[8]]; // -Z column
};

describe('camera', () => {
  it('follows the convention: yaw 0 looks down -Z, +90 looks to +X, pitch up looks +Y', () => {
    const close = (a: number[], b: number[]) => a.forEach((v, i) => expect(v).toBeCloseTo(b[i], 12));
    close(forward(pose(0, 0)), [0, 0, -1]);
    close(forward(pose(90, 0)), [1, 0, 0]);
    close(forward(pose(0, 90)), [0, 1, 0]);
  });

  it('rotations are orthonormal and the view matrix inverts the pose', () => {
    const p = pose(37, -12, [1, 2, 3]);
    const r = cameraRotation(p);
    for (let i = 0; i < 3; i++) {
      for (let j = 0; j < 3; j++) {
        const dot = r[i] * r[j] + r[3 + i] * r[3 + j] + r[6 + i] * r[6 + j];
        expect(dot).toBeCloseTo(i === j ? 1 : 0, 12);
      }
    }
    const v = viewMatrix(p);
    const cam = [0, 1, 2].map((row) => v[row] * 1 + v[4 + row] * 2 + v[8 + row] * 3 + v[12 + row]);
    cam.forEach((c) => expect(c).toBeCloseTo(0, 5)); // the camera's own position maps to the origin
  });

  it('builds the view matrix (gl-matrix) as R^T and -R^T p written out, float for float', () => {
    for (const p of [pose(37, -12, [1, 2, 3]), pose(-170.5, 64, [-40.25, 1.6, 1e3]), pose(0.01, -89, [0.3, -0.2, 0.1])]) {
      const r = cameraRotation(p);
      const want = new Float32Array(16);
      for (let row = 0; row < 3; row++) {
        for (let col = 0; col < 3; col++) want[col * 4 + row] = r[col * 3 + row];
        want[12 + row] = -(r[row] * p.position[0] + r[3 + row] * p.position[1] + r[6 + row] * p.position[2]);
      }
      want[15] = 1;
      expect(viewMatrix(p)).toEqual(want);
    }
  });

  it('takes points into the camera frame as the view matrix does, and camera directions back out', () => {
    const p = pose(-63, 21, [0.4, 1.6, -2]);
    const v = viewMatrix(p);
    const q: [number, number, number] = [1.5, -0.25, 3];
    const cam = toCameraFrame(p, q);
    cam.forEach((c, row) => expect(c).toBeCloseTo(v[row] * q[0] + v[4 + row] * q[1] + v[8 + row] * q[2] + v[12 + row], 5));
    const back = cameraToWorld(p, cam).map((d, a) => d + p.position[a]);
    back.forEach((c, a) => expect(c).toBeCloseTo(q[a], 12));
    cameraToWorld(p, [0, 0, -1]).forEach((c, a) => expect(c).toBeCloseTo(forward(p)[a], 12));
  });

  it('projects the near and far planes to depth 0 and 1 (WebGPU clip space)', () => {
    const m = projectionMatrix(60, 1.5, 0.1, 100);
    const depth = (z: number) => (m[10] * z + m[14]) / (m[11] * z);
    expect(depth(-0.1)).toBeCloseTo(0, 6);
    expect(depth(-100)).toBeCloseTo(1, 6);
  });

  it('round-trips the #cam= fragment and rejects nonsense', () => {
    const p: CameraPose = { position: [1.25, -0.5, 3], yaw: -45.5, pitch: 10, fovY: 75 };
    const text = formatCameraFragment(p);
    expect(text).toBe('cam=1.25,-0.5,3,-45.5,10,75');
    expect(parseCameraFragment(`#${text}&ui=0`)).toEqual(p);
    for (const bad of ['#cam=1,2,3', '#cam=1,2,3,4,95,60', '#cam=a,b,c,d,e,f', '#cam=0,0,0,0,0,0', '#ui=0']) {
      expect(parseCameraFragment(bad)).toBeNull();
    }
  });
});
