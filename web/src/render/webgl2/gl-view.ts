/**
 * A view as the WebGL2 renderer draws it: world -> camera matrix, camera centre, pinhole intrinsics in
 * pixels (fx, fy, principal point with a top-left origin, the reference rasteriser's image convention)
 * and the viewport it fills in the framebuffer (WebGL's bottom-left origin). From a CameraPose (the
 * desktop viewer: symmetric frustum, focal from the vertical FOV) or from an XR view's projection matrix
 * (possibly asymmetric, as headsets' are).
 */
import { focalPixels, viewMatrix, type CameraPose, type Mat4 } from '../../camera/camera';

export interface GlView {
  view: Mat4;
  position: [number, number, number];
  fx: number;
  fy: number;
  cx: number;
  cy: number;
  /** viewport in the framebuffer, pixels, bottom-left origin */
  x: number;
  y: number;
  width: number;
  height: number;
}

export function viewFromPose(pose: CameraPose, width: number, height: number): GlView {
  const f = focalPixels(pose.fovY, height);
  return { view: viewMatrix(pose), position: [...pose.position], fx: f, fy: f, cx: width / 2, cy: height / 2, x: 0, y: 0, width, height };
}

/**
 * From a column-major GL projection matrix (clip = P * camera, camera looking down -Z) and a viewport:
 * x_ndc = P0 x / -z - P8, so pixel x = w/2 (1 + x_ndc) gives fx = P0 w / 2 and cx = w/2 (1 - P8); image
 * y runs down: y_ndc = P5 y / -z - P9, pixel y = h/2 (1 - y_ndc) gives fy = P5 h / 2 and cy = h/2 (1 + P9).
 */
export function viewFromProjection(view: ArrayLike<number>, projection: ArrayLike<number>, viewport: { x: number; y: number; width: number; height: number }): GlView {
  const { width, height } = viewport;
  const m = Float32Array.from(view);
  return {
    view: m,
    position: cameraCentre(m),
    fx: (projection[0] * width) / 2,
    fy: (projection[5] * height) / 2,
    cx: (width / 2) * (1 - projection[8]),
    cy: (height / 2) * (1 + projection[9]),
    x: viewport.x,
    y: viewport.y,
    width,
    height,
  };
}

/** The camera centre of a rigid world -> camera matrix: -R^T t. */
export function cameraCentre(view: ArrayLike<number>): [number, number, number] {
  const t = [view[12], view[13], view[14]];
  return [0, 1, 2].map((c) => -(view[c * 4] * t[0] + view[c * 4 + 1] * t[1] + view[c * 4 + 2] * t[2])) as [number, number, number];
}

export function sameMatrix(a: ArrayLike<number> | null, b: ArrayLike<number>): boolean {
  if (!a || a.length !== b.length) return false;
  for (let i = 0; i < a.length; i++) if (a[i] !== b[i]) return false;
  return true;
}
