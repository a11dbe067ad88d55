import { describe, expect, it } from 'vitest';
import { cross, dot, normalize, quatAxisAngle, quatConjugate, quatMul, quatNormalize, quatRotate, type Quat, type Vec3 } from './vec';

const close = (a: readonly number[], b: readonly number[], eps = 1e-12) => a.forEach((v, i) => expect(Math.abs(v - b[i])).toBeLessThan(eps));

describe('vec (gl-matrix, tuples in and out)', () => {
  it('keeps the conventions picking and dragging rely on: a * b applies b first, turns are right-handed', () => {
    const a = quatNormalize([0.3, -0.5, 0.2, 0.8]);
    const b = quatNormalize([-0.1, 0.4, 0.7, 0.5]);
    const v: Vec3 = [0.7, -1.2, 2.5];
    close(quatRotate(quatMul(a, b), v), quatRotate(a, quatRotate(b, v)));
    close(quatRotate(quatAxisAngle([0, 0, 2], Math.PI / 2), [1, 0, 0]), [0, 1, 0]); // +X to +Y about +Z; the axis is normalised
    close(quatRotate(quatConjugate(a), quatRotate(a, v)), v);
    expect(Array.isArray(quatMul(a, b)) && Array.isArray(cross(v, v))).toBe(true); // tuples (doubles), not Float32Array
  });

  it('leaves zero vectors and quaternions zero when normalising', () => {
    expect(normalize([0, 0, 0])).toEqual([0, 0, 0]);
    expect(quatNormalize([0, 0, 0, 0] as Quat)).toEqual([0, 0, 0, 0]);
    close([dot(normalize([3, 0, 4]), [3, 0, 4])], [5]);
  });
});
