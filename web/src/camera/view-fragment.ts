/**
 * The URL fragment as the view's state: `#cam=x,y,z,yaw,pitch,fov` (camera.ts) and `ui=0` (canvas
 * only). Read once on load; written while flying, at most every THROTTLE_MS, with a trailing write
 * so the last pose always lands (history.replaceState: no history entry per frame).
 */
import { formatCameraFragment, parseCameraFragment, type CameraPose } from './camera';

export const THROTTLE_MS = 250;

export interface ViewFragment {
  pose: CameraPose | null;
  showUi: boolean;
}

export function readViewFragment(hash: string): ViewFragment {
  const params = new URLSearchParams(hash.replace(/^#/, ''));
  return { pose: parseCameraFragment(hash), showUi: params.get('ui') !== '0' };
}

/** The fragment for a pose, keeping every other parameter (ui=0 and anything else) as it was. */
export function withPose(hash: string, pose: CameraPose): string {
  const others = hash.replace(/^#/, '').split('&').filter((p) => p && !p.startsWith('cam='));
  return `#${[formatCameraFragment(pose), ...others].join('&')}`;
}

export class FragmentWriter {
  private last = 0;
  private timer: ReturnType<typeof setTimeout> | null = null;
  private pending: CameraPose | null = null;

  write(pose: CameraPose): void {
    this.pending = pose;
    const wait = this.last + THROTTLE_MS - performance.now();
    if (wait <= 0) this.flush();
    else this.timer ??= setTimeout(() => this.flush(), wait);
  }

  flush(): void {
    if (this.timer) clearTimeout(this.timer);
    this.timer = null;
    if (!this.pending) return;
    history.replaceState(history.state, '', `${location.pathname}${location.search}${withPose(location.hash, this.pending)}`);
    this.pending = null;
    this.last = performance.now();
  }

  destroy(): void {
    if (this.timer) clearTimeout(this.timer);
  }
}
