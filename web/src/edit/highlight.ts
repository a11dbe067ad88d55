/**
 * The selection's highlight: the object's bounds (an oriented box: its frame's box under its transform)
 * drawn as a wireframe on a 2D canvas over the 3D view, so the splat image itself is never altered.
 * `boxSegments` is the projection (near-plane clipped), tested; `drawHighlight` only strokes them.
 */
import { focalPixels, toCameraFrame, type CameraPose } from '../camera/camera';
import type { Transform } from '../scene/scene';
import { toWorld } from './drag';
import type { Aabb } from './picking';
import type { Vec3 } from './vec';

export type Segment = [number, number, number, number];

const EDGES = [[0, 1], [2, 3], [4, 5], [6, 7], [0, 2], [1, 3], [4, 6], [5, 7], [0, 4], [1, 5], [2, 6], [3, 7]];

/** Camera-frame point in front of the camera -> device pixels (the rasterisers' convention). */
export function projectCamera(c: Vec3, focal: number, width: number, height: number): [number, number] {
  return [width / 2 + (focal * c[0]) / -c[2], height / 2 - (focal * c[1]) / -c[2]];
}

/** The 12 edges of `box` (object frame) under `transform`, in device pixels; edges behind `near` are clipped. */
export function boxSegments(pose: CameraPose, transform: Transform, box: Aabb, width: number, height: number, near = 0.05): Segment[] {
  const corners = [0, 1, 2, 3, 4, 5, 6, 7].map((k) => toCameraFrame(pose, toWorld(transform, [
    k & 1 ? box.max[0] : box.min[0], k & 2 ? box.max[1] : box.min[1], k & 4 ? box.max[2] : box.min[2],
  ])));
  const f = focalPixels(pose.fovY, height);
  const out: Segment[] = [];
  for (const [i, j] of EDGES) {
    let a = corners[i];
    let b = corners[j];
    const za = -a[2] - near;
    const zb = -b[2] - near;
    if (za <= 0 && zb <= 0) continue;
    if (za <= 0 || zb <= 0) {
      const s = za / (za - zb); // where the edge crosses the near plane
      const cut: Vec3 = [a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1]), a[2] + s * (b[2] - a[2])];
      if (za <= 0) a = cut;
      else b = cut;
    }
    const [x0, y0] = projectCamera(a, f, width, height);
    const [x1, y1] = projectCamera(b, f, width, height);
    out.push([x0, y0, x1, y1]);
  }
  return out;
}

export function drawHighlight(ctx: CanvasRenderingContext2D, segments: readonly Segment[], state: 'selected' | 'pending'): void {
  ctx.clearRect(0, 0, ctx.canvas.width, ctx.canvas.height);
  if (segments.length === 0) return;
  ctx.lineWidth = Math.max(1, Math.round(ctx.canvas.height / 400));
  ctx.strokeStyle = state === 'pending' ? 'rgba(255, 200, 80, 0.95)' : 'rgba(120, 190, 255, 0.95)';
  ctx.setLineDash(state === 'pending' ? [6, 4] : []);
  ctx.beginPath();
  for (const [x0, y0, x1, y1] of segments) {
    ctx.moveTo(x0, y0);
    ctx.lineTo(x1, y1);
  }
  ctx.stroke();
}
