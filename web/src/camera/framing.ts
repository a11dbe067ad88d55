/**
 * A start view for a loose splat file, which (unlike a Strata bundle) need not be captured from the
 * origin: keep the origin when it lies inside the bulk of the splats (a capture seen from within),
 * else stand back on +Z far enough to see the bulk whole, looking down -Z at its centre.
 */
import type { CameraPose } from './camera';

const SAMPLES = 20_000;

/** The 5th..95th percentile box of the centres (outliers and floaters do not count). */
export function bulkBounds(positions: Float32Array, count: number): { lo: number[]; hi: number[] } | null {
  if (count === 0) return null;
  const step = Math.max(1, Math.floor(count / SAMPLES));
  const axes = [[], [], []] as number[][];
  for (let i = 0; i < count; i += step) for (let a = 0; a < 3; a++) axes[a].push(positions[i * 3 + a]);
  const lo: number[] = [];
  const hi: number[] = [];
  for (const values of axes) {
    values.sort((x, y) => x - y);
    lo.push(values[Math.floor(0.05 * (values.length - 1))]);
    hi.push(values[Math.ceil(0.95 * (values.length - 1))]);
  }
  return { lo, hi };
}

export function framingPose(positions: Float32Array, count: number, fovY = 60): CameraPose {
  const origin: CameraPose = { position: [0, 0, 0], yaw: 0, pitch: 0, fovY };
  const box = bulkBounds(positions, count);
  if (!box || box.lo.every((v, a) => v <= 0 && 0 <= box.hi[a])) return origin;
  const centre = box.lo.map((v, a) => (v + box.hi[a]) / 2);
  const radius = Math.max(1e-3, Math.hypot(...box.hi.map((v, a) => (v - box.lo[a]) / 2)));
  const distance = radius / Math.tan(((fovY / 2) * Math.PI) / 180);
  return { position: [centre[0], centre[1], box.hi[2] + distance], yaw: 0, pitch: 0, fovY };
}
