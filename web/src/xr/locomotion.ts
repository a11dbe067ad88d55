/**
 * Thumbstick locomotion, pure: the left stick moves smoothly on the horizontal plane along where the head
 * faces (forward = stick up, whose axis value is negative on xr-standard gamepads), the right stick snap-
 * turns by SNAP_DEGREES once per push past SNAP_ON (re-armed below SNAP_OFF), about the head. With the
 * scene's walkable region set, the stick moves the head only over walkable cells (sliding along the
 * boundary, camera/walk.ts) and keeps its height in the walker's band; the user's own steps are not held back.
 */
import { constrainEye, type WalkableGrid } from '../camera/walk';
import { turnAbout, type Rig, type Vec3 } from './xr-math';

export interface LocomotionSettings {
  /** metres per second at full deflection */
  speed: number;
  deadzone: number;
  snapDegrees: number;
  snapOn: number;
  snapOff: number;
}

export const DEFAULT_LOCOMOTION: LocomotionSettings = { speed: 1.5, deadzone: 0.15, snapDegrees: 30, snapOn: 0.7, snapOff: 0.3 };

export interface Sticks {
  /** left thumbstick x, y (-1..1; y < 0 pushed forward) */
  move: [number, number];
  /** right thumbstick x */
  turn: number;
}

export class Locomotion {
  private armed = true;
  /** scene.json "walkable" of the scene walked through; null: the stick moves anywhere */
  walkable: WalkableGrid | null = null;

  constructor(readonly settings: LocomotionSettings = DEFAULT_LOCOMOTION) {}

  /** The rig after `dt` seconds of this input; `heading`: the head's world yaw (degrees); `headWorld`: its position. */
  step(rig: Rig, sticks: Sticks, heading: number, headWorld: Vec3, dt: number): Rig {
    const s = this.settings;
    let next = rig;
    const [x, y] = sticks.move;
    const mag = Math.hypot(x, y);
    if (mag > s.deadzone) {
      // rescale past the deadzone so motion starts at zero, capped at full speed
      const k = (Math.min(1, (mag - s.deadzone) / (1 - s.deadzone)) / mag) * s.speed * dt;
      const h = (heading * Math.PI) / 180;
      const forward = [Math.sin(h), 0, -Math.cos(h)];
      const right = [Math.cos(h), 0, Math.sin(h)];
      let d = [0, 1, 2].map((i) => k * (-y * forward[i] + x * right[i]));
      if (this.walkable) {
        const to = constrainEye(this.walkable, headWorld, [headWorld[0] + d[0], headWorld[1] + d[1], headWorld[2] + d[2]]);
        d = [0, 1, 2].map((i) => to[i] - headWorld[i]);
      }
      next = { position: [rig.position[0] + d[0], rig.position[1] + d[1], rig.position[2] + d[2]], yaw: rig.yaw };
      headWorld = [headWorld[0] + d[0], headWorld[1] + d[1], headWorld[2] + d[2]];
    }
    const t = sticks.turn;
    if (this.armed && Math.abs(t) > s.snapOn) {
      this.armed = false;
      next = turnAbout(next, headWorld, Math.sign(t) * s.snapDegrees);
    } else if (!this.armed && Math.abs(t) < s.snapOff) {
      this.armed = true;
    }
    return next;
  }
}

/** xr-standard gamepad: the thumbstick is axes 2, 3 (touchpad-less controllers may report it as 0, 1). */
export function thumbstick(gamepad: Gamepad | null | undefined): [number, number] {
  if (!gamepad) return [0, 0];
  const a = gamepad.axes;
  return a.length >= 4 ? [a[2], a[3]] : a.length >= 2 ? [a[0], a[1]] : [0, 0];
}
