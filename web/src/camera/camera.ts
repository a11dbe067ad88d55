/**
 * The viewer's camera in Strata's world frame (RUB, metres): position, yaw (degrees, 0 looks down
 * -Z, positive turns towards +X), pitch (degrees, positive looks up), vertical FOV. The same
 * convention as the Python ground-truth camera (strata.backends.procedural.render.Camera).
 */
import { mat3, mat4, vec3, type ReadonlyVec3 } from 'gl-matrix';

export interface CameraPose {
  position: [number, number, number];
  yaw: number;
  pitch: number;
  fovY: number;
}

/** What one frame of navigation asks for, whether flying or walking. */
export interface MoveInput {
  /** -1..1 along the view (walking: the horizontal heading), the camera's right, and world up */
  forward: number;
  right: number;
  up: number;
  fast: boolean;
  /** look deltas in pixels since the last step (right, down) */
  lookX: number;
  lookY: number;
}

export interface MoveSettings {
  /** metres per second */
  speed: number;
  /** multiplier while shift is held */
  fastFactor: number;
  /** degrees per pixel of look */
  lookDegreesPerPixel: number;
}

/** The pose's yaw and pitch after a look of (lookX, lookY) pixels: yaw wrapped to [-180, 180), pitch within +-89. */
export function look(pose: CameraPose, input: MoveInput, settings: MoveSettings): { yaw: number; pitch: number } {
  const yaw = pose.yaw + input.lookX * settings.lookDegreesPerPixel;
  const pitch = Math.max(-89, Math.min(89, pose.pitch - input.lookY * settings.lookDegreesPerPixel));
  return { yaw: ((((yaw + 180) % 360) + 360) % 360) - 180, pitch };
}

/** Metres moved this frame. */
export function stepLength(input: MoveInput, dt: number, settings: MoveSettings): number {
  return settings.speed * (input.fast ? settings.fastFactor : 1) * dt;
}

export type Mat3 = [number, number, number, number, number, number, number, number, number];
export type Mat4 = Float32Array; // column-major, 16

const rad = (d: number) => (d * Math.PI) / 180;

/** Camera -> world rotation, row-major; columns are the camera's right, up and back axes. */
export function cameraRotation(pose: CameraPose): Mat3 {
  const y = rad(pose.yaw);
  const p = rad(pose.pitch);
  const cy = Math.cos(y), sy = Math.sin(y), cp = Math.cos(p), sp = Math.sin(p);
  // R = Ry(yaw towards +X) * Rx(pitch up)
  return [cy, -sy * sp, -sy * cp, 0, cp, -sp, sy, cy * sp, cy * cp];
}

/** A world point in the camera frame (x right, y up, z back): R^T (p - position), in double precision. */
export function toCameraFrame(pose: CameraPose, p: ReadonlyVec3): [number, number, number] {
  // the row-major R laid out column-major (gl-matrix's order) is R^T
  return vec3.transformMat3([0, 0, 0], vec3.subtract([0, 0, 0], p, pose.position), cameraRotation(pose)) as [number, number, number];
}

/** A camera-frame direction (x right, y up, z back) in the world: R d. */
export function cameraToWorld(pose: CameraPose, d: ReadonlyVec3): [number, number, number] {
  const r = cameraRotation(pose);
  return vec3.transformMat3([0, 0, 0], d, mat3.transpose(new Array<number>(9), r)) as [number, number, number];
}

/** World -> camera view matrix (column-major 4x4): R^T T(-position), built in double precision. */
export function viewMatrix(pose: CameraPose): Mat4 {
  const r = cameraRotation(pose);
  // the row-major R laid out column-major is R^T, the view's rotation
  const view = mat4.set(new Array<number>(16), r[0], r[1], r[2], 0, r[3], r[4], r[5], 0, r[6], r[7], r[8], 0, 0, 0, 0, 1);
  return new Float32Array(mat4.translate(view, view, vec3.negate([0, 0, 0], pose.position)));
}

/** Perspective projection for WebGPU clip space (z in [0, 1]), column-major. */
export function projectionMatrix(fovYDeg: number, aspect: number, near: number, far: number): Mat4 {
  return mat4.perspectiveZO(new Float32Array(16), rad(fovYDeg), aspect, near, far) as Mat4;
}

/** Focal length in pixels for an image of the given height (the rasterisers' convention). */
export function focalPixels(fovYDeg: number, heightPx: number): number {
  return heightPx / 2 / Math.tan(rad(fovYDeg) / 2);
}

/** `#cam=x,y,z,yaw,pitch,fov` (metres, degrees), the shareable-view fragment. */
export function formatCameraFragment(pose: CameraPose): string {
  const n = (v: number, d: number) => Number(v.toFixed(d)).toString();
  return `cam=${pose.position.map((v) => n(v, 3)).join(',')},${n(pose.yaw, 2)},${n(pose.pitch, 2)},${n(pose.fovY, 2)}`;
}

export function parseCameraFragment(hash: string): CameraPose | null {
  const params = new URLSearchParams(hash.replace(/^#/, ''));
  const raw = params.get('cam');
  if (raw === null) return null;
  const v = raw.split(',').map(Number);
  if (v.length !== 6 || v.some((x) => !Number.isFinite(x))) return null;
  const [x, y, z, yaw, pitch, fovY] = v;
  if (Math.abs(pitch) > 90 || fovY <= 1 || fovY >= 179 || [x, y, z].some((c) => Math.abs(c) > 1e5)) return null;
  return { position: [x, y, z], yaw, pitch, fovY };
}
