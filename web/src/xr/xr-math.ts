/**
 * WebXR matrix handling, pure. The XR runtime reports poses in its tracking space (the reference space);
 * the walkthrough places that space in the scene with a *rig*: world <- tracking = T(position) Ry(yaw),
 * yaw in the viewer's convention (degrees, positive turns from -Z towards +X; camera.ts). Thumbstick
 * locomotion moves and turns the rig, never the tracked poses. Matrices are column-major 4x4.
 */
import type { CameraPose } from '../camera/camera';

export type Vec3 = [number, number, number];
export type Mat4 = Float32Array;

export interface Rig {
  position: Vec3;
  /** degrees */
  yaw: number;
}

const rad = (d: number) => (d * Math.PI) / 180;

export function multiply(a: ArrayLike<number>, b: ArrayLike<number>): Mat4 {
  const out = new Float32Array(16);
  for (let c = 0; c < 4; c++) {
    for (let r = 0; r < 4; r++) {
      let s = 0;
      for (let k = 0; k < 4; k++) s += a[k * 4 + r] * b[c * 4 + k];
      out[c * 4 + r] = s;
    }
  }
  return out;
}

/** Inverse of a rigid transform (rotation + translation). */
export function invertRigid(m: ArrayLike<number>): Mat4 {
  const out = new Float32Array(16);
  for (let r = 0; r < 3; r++) for (let c = 0; c < 3; c++) out[c * 4 + r] = m[r * 4 + c];
  for (let r = 0; r < 3; r++) out[12 + r] = -(out[r] * m[12] + out[4 + r] * m[13] + out[8 + r] * m[14]);
  out[15] = 1;
  return out;
}

/** world <- tracking */
export function rigMatrix(rig: Rig): Mat4 {
  const c = Math.cos(rad(rig.yaw));
  const s = Math.sin(rad(rig.yaw));
  // Ry as cameraRotation(yaw, pitch 0): columns (c, 0, s), (0, 1, 0), (-s, 0, c)
  return new Float32Array([c, 0, s, 0, 0, 1, 0, 0, -s, 0, c, 0, rig.position[0], rig.position[1], rig.position[2], 1]);
}

/** An XR view's world -> eye matrix: (eye <- tracking) (tracking <- world). */
export function worldView(eyeFromTracking: ArrayLike<number>, rig: Rig): Mat4 {
  return multiply(eyeFromTracking, invertRigid(rigMatrix(rig)));
}

export function transformPoint(m: ArrayLike<number>, p: ArrayLike<number>): Vec3 {
  return [0, 1, 2].map((r) => m[r] * p[0] + m[4 + r] * p[1] + m[8 + r] * p[2] + m[12 + r]) as Vec3;
}

export function transformDirection(m: ArrayLike<number>, d: ArrayLike<number>): Vec3 {
  return [0, 1, 2].map((r) => m[r] * d[0] + m[4 + r] * d[1] + m[8 + r] * d[2]) as Vec3;
}

/** Yaw (degrees, viewer convention) of a pose matrix's forward (-Z) axis, ignoring pitch and roll. */
export function headingOf(pose: ArrayLike<number>): number {
  const fx = -pose[8];
  const fz = -pose[10];
  return (Math.atan2(fx, -fz) * 180) / Math.PI;
}

/** The rig that puts the tracked head (tracking <- head `head`) where the desktop camera was, facing its yaw. */
export function alignRig(camera: CameraPose, head: ArrayLike<number>): Rig {
  const yaw = camera.yaw - headingOf(head);
  const h = transformDirection(rigMatrix({ position: [0, 0, 0], yaw }), [head[12], head[13], head[14]]);
  return { position: [camera.position[0] - h[0], camera.position[1] - h[1], camera.position[2] - h[2]], yaw };
}

/** Turn the rig by `degrees` about the vertical through the head's world position (the head stays put). */
export function turnAbout(rig: Rig, headWorld: Vec3, degrees: number): Rig {
  const p: Vec3 = [rig.position[0] - headWorld[0], rig.position[1] - headWorld[1], rig.position[2] - headWorld[2]];
  const r = transformDirection(rigMatrix({ position: [0, 0, 0], yaw: degrees }), p);
  return { position: [headWorld[0] + r[0], headWorld[1] + r[1], headWorld[2] + r[2]], yaw: rig.yaw + degrees };
}

/** The desktop camera at the head's world pose (pitch from its forward axis; roll dropped). */
export function poseOfHead(headWorld: ArrayLike<number>, fovY: number): CameraPose {
  const fy = -headWorld[9];
  const pitch = (Math.asin(Math.max(-1, Math.min(1, fy))) * 180) / Math.PI;
  return { position: [headWorld[12], headWorld[13], headWorld[14]], yaw: headingOf(headWorld), pitch, fovY };
}
