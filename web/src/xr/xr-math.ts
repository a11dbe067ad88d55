/**
 * WebXR matrix handling, pure. The XR runtime reports poses in its tracking space (the reference space);
 * the walkthrough places that space in the scene with a *rig*: world <- tracking = T(position) Ry(yaw),
 * yaw in the viewer's convention (degrees, positive turns from -Z towards +X; camera.ts). Thumbstick
 * locomotion moves and turns the rig, never the tracked poses. Matrices are column-major 4x4.
 */
import { mat3, mat4, vec3, type ReadonlyMat4, type ReadonlyVec3 } from 'gl-matrix';
import type { CameraPose } from '../camera/camera';

export type Vec3 = [number, number, number];
export type Mat4 = Float32Array;

export interface Rig {
  position: Vec3;
  /** degrees */
  yaw: number;
}

const rad = (d: number) => (d * Math.PI) / 180;

/** a b (column-major 4x4): apply b first */
export const multiply = (a: ReadonlyMat4, b: ReadonlyMat4): Mat4 => mat4.multiply(new Float32Array(16), a, b) as Mat4;

/** Inverse of a rigid transform (rotation + translation). */
export function invertRigid(m: ReadonlyMat4): Mat4 {
  const out = mat4.invert(new Float32Array(16), m);
  if (!out) throw new Error('invertRigid: the matrix is singular (not a rigid transform)');
  return out as Mat4;
}

/** world <- tracking: T(position) Ry(yaw), the yaw as cameraRotation's (positive turns -Z towards +X: a negative turn about +Y) */
export function rigMatrix(rig: Rig): Mat4 {
  const m = mat4.fromTranslation(new Float32Array(16), rig.position);
  return mat4.rotateY(m, m, -rad(rig.yaw)) as Mat4;
}

/** An XR view's world -> eye matrix: (eye <- tracking) (tracking <- world). */
export function worldView(eyeFromTracking: ReadonlyMat4, rig: Rig): Mat4 {
  return multiply(eyeFromTracking, invertRigid(rigMatrix(rig)));
}

export const transformPoint = (m: ReadonlyMat4, p: ReadonlyVec3): Vec3 => vec3.transformMat4([0, 0, 0], p, m) as Vec3;

export const transformDirection = (m: ReadonlyMat4, d: ReadonlyVec3): Vec3 => vec3.transformMat3([0, 0, 0], d, mat3.fromMat4(mat3.create(), m)) as Vec3;

/** Yaw (degrees, viewer convention) of a pose matrix's forward (-Z) axis, ignoring pitch and roll. */
export function headingOf(pose: ReadonlyMat4): number {
  const fx = -pose[8];
  const fz = -pose[10];
  return (Math.atan2(fx, -fz) * 180) / Math.PI;
}

/** The rig that puts the tracked head (tracking <- head `head`) where the desktop camera was, facing its yaw. */
export function alignRig(camera: CameraPose, head: ReadonlyMat4): Rig {
  const yaw = camera.yaw - headingOf(head);
  const h = transformDirection(rigMatrix({ position: [0, 0, 0], yaw }), [head[12], head[13], head[14]]);
  return { position: vec3.subtract([0, 0, 0], camera.position, h) as Vec3, yaw };
}

/** Turn the rig by `degrees` about the vertical through the head's world position (the head stays put). */
export function turnAbout(rig: Rig, headWorld: Vec3, degrees: number): Rig {
  const position = vec3.rotateY([0, 0, 0], rig.position, headWorld, -rad(degrees)) as Vec3;
  return { position, yaw: rig.yaw + degrees };
}

/** The desktop camera at the head's world pose (pitch from its forward axis; roll dropped). */
export function poseOfHead(headWorld: ReadonlyMat4, fovY: number): CameraPose {
  const fy = -headWorld[9];
  const pitch = (Math.asin(Math.max(-1, Math.min(1, fy))) * 180) / Math.PI;
  return { position: [headWorld[12], headWorld[13], headWorld[14]], yaw: headingOf(headWorld), pitch, fovY };
}
