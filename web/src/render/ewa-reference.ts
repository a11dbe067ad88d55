/**
 * CPU reference of the EWA projection the WebGPU preprocess pass will run per Gaussian: 3D covariance
 * from scale + rotation, the view Jacobian clamped to FRUSTUM_CLAMP x the frustum, + the LOW_PASS px^2 low-pass
 * (raster-constants.ts), 2D conic.
 * The same formula as the Python reference rasteriser (strata/ops/rasterize_reference.py), tested
 * against it; the GPU pass will be tested against this.
 */
import { cameraRotation, focalPixels, type CameraPose } from '../camera/camera';
import { REFERENCE } from './raster-constants';

const { LOW_PASS, FRUSTUM_CLAMP } = REFERENCE;

export interface Projected {
  visible: boolean;
  /** image coordinates, pixels (pixel centres at +0.5) */
  mean: [number, number];
  /** 2D covariance [a, b, c] = [[a, b], [b, c]], pixels^2 */
  cov: [number, number, number];
  /** view depth, metres (> 0 in front) */
  depth: number;
}

export function projectGaussian(position: ArrayLike<number>, scale: ArrayLike<number>, rotation: ArrayLike<number>,
                                pose: CameraPose, width: number, height: number, near = 0.05): Projected {
  const r = cameraRotation(pose);
  const f = focalPixels(pose.fovY, height);
  const d = [position[0] - pose.position[0], position[1] - pose.position[1], position[2] - pose.position[2]];
  // camera coordinates: pc = R^T d
  const pc = [0, 1, 2].map((i) => r[0 * 3 + i] * d[0] + r[1 * 3 + i] * d[1] + r[2 * 3 + i] * d[2]);
  const z = -pc[2];
  const visible = z > near;
  const zs = visible ? z : 1;
  const mean: [number, number] = [width / 2 + (f * pc[0]) / zs, height / 2 - (f * pc[1]) / zs];
  // world covariance M M^T with M = Rq S
  const [qx, qy, qz, qw] = normalise([rotation[0], rotation[1], rotation[2], rotation[3]]);
  const rq = [
    1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy),
    2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx),
    2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy),
  ];
  const m = rq.map((v, k) => v * scale[k % 3]);
  const sigma = (i: number, j: number) => m[i * 3] * m[j * 3] + m[i * 3 + 1] * m[j * 3 + 1] + m[i * 3 + 2] * m[j * 3 + 2];
  // camera covariance W Sigma W^T, W = R^T
  const w = (i: number, k: number) => r[k * 3 + i];
  const camCov = (i: number, j: number) => {
    let s = 0;
    for (let a = 0; a < 3; a++) for (let b = 0; b < 3; b++) s += w(i, a) * sigma(a, b) * w(j, b);
    return s;
  };
  const limX = (FRUSTUM_CLAMP * width) / 2 / f;
  const limY = (FRUSTUM_CLAMP * height) / 2 / f;
  const tx = Math.max(-limX, Math.min(limX, pc[0] / zs)) * zs;
  const ty = Math.max(-limY, Math.min(limY, pc[1] / zs)) * zs;
  const j = [[f / zs, 0, (f * tx) / (zs * zs)], [0, -f / zs, (-f * ty) / (zs * zs)]];
  const cov2 = (a: number, b: number) => {
    let s = 0;
    for (let i = 0; i < 3; i++) for (let k = 0; k < 3; k++) s += j[a][i] * camCov(i, k) * j[b][k];
    return s;
  };
  return { visible, mean, cov: [cov2(0, 0) + LOW_PASS, cov2(0, 1), cov2(1, 1) + LOW_PASS], depth: z };
}

function normalise(q: number[]): number[] {
  const n = Math.hypot(q[0], q[1], q[2], q[3]);
  return q.map((v) => v / n);
}
