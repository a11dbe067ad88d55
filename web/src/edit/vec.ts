/**
 * Vector and quaternion arithmetic for picking and dragging (world frame RUB, metres; quaternions xyzw,
 * SPEC.md section 1), on gl-matrix. Values are plain tuples -- transforms are JSON and these run a few
 * times per pointer event -- so each function hands gl-matrix a fresh tuple as its `out` and the maths
 * stays in double precision (gl-matrix's own create() would make a Float32Array).
 */
import { quat, vec3 } from 'gl-matrix';
import type { Quat, Vec3 } from '../scene/scene';

export type { Quat, Vec3 };

const v3 = (): Vec3 => [0, 0, 0];
const q4 = (): Quat => [0, 0, 0, 1];

export const add = (a: Vec3, b: Vec3) => vec3.add(v3(), a, b) as Vec3;
export const sub = (a: Vec3, b: Vec3) => vec3.subtract(v3(), a, b) as Vec3;
export const scale = (a: Vec3, s: number) => vec3.scale(v3(), a, s) as Vec3;
export const dot = (a: Vec3, b: Vec3): number => vec3.dot(a, b);
export const cross = (a: Vec3, b: Vec3) => vec3.cross(v3(), a, b) as Vec3;
export const length = (a: Vec3): number => vec3.length(a);
/** unit length; the zero vector stays zero */
export const normalize = (a: Vec3) => vec3.normalize(v3(), a) as Vec3;

/** Hamilton product a * b (apply b first, then a). */
export const quatMul = (a: Quat, b: Quat) => quat.multiply(q4(), a, b) as Quat;
/** unit length; the zero quaternion stays zero */
export const quatNormalize = (q: Quat) => quat.normalize(q4(), q) as Quat;
export const quatConjugate = (q: Quat) => quat.conjugate(q4(), q) as Quat;
/** Rotation by `angle` radians about `axis` (normalised here; right-handed). */
export const quatAxisAngle = (axis: Vec3, angle: number) => quat.setAxisAngle(q4(), normalize(axis), angle) as Quat;
/** v rotated by the unit quaternion q. */
export const quatRotate = (q: Quat, v: Vec3) => vec3.transformQuat(v3(), v, q) as Vec3;
