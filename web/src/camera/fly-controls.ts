/**
 * Free-fly navigation: WASD / arrows move along the view, Q / E down / up, shift goes faster, the
 * wheel changes speed; mouse drag looks (or pointer lock after a double-click, Esc to leave); touch:
 * one finger looks, two fingers move (pinch forward / back, drag sideways / up). Movement is in metres
 * per second times the frame time, so it does not depend on the frame rate. G toggles walk mode
 * (walk.ts: on the horizontal plane, inside the scene's walkable region when it has one). Call destroy().
 */
import { cameraRotation, look, stepLength, type CameraPose, type MoveInput, type MoveSettings } from './camera';
import { enterWalk, walkStep, type WalkableGrid } from './walk';

export type MoveMode = 'fly' | 'walk';

export type FlyInput = MoveInput;
export type FlySettings = MoveSettings;

export const DEFAULT_FLY: FlySettings = { speed: 1.5, fastFactor: 4, lookDegreesPerPixel: 0.2 };
export const MIN_SPEED = 0.05;
export const MAX_SPEED = 200;

/** One step of free flight: pure, so tests can drive it. */
export function stepPose(pose: CameraPose, input: FlyInput, dt: number, settings: FlySettings = DEFAULT_FLY): CameraPose {
  const { yaw, pitch } = look(pose, input, settings);
  const r = cameraRotation({ ...pose, yaw, pitch });
  const col = (j: number) => [r[j], r[3 + j], r[6 + j]];
  const right = col(0);
  const back = col(2);
  const step = stepLength(input, dt, settings);
  const position = pose.position.map((p, i) => p + step * (input.forward * -back[i] + input.right * right[i] + (i === 1 ? input.up : 0))) as [number, number, number];
  return { position, yaw, pitch, fovY: pose.fovY };
}

const KEYS: Record<string, [keyof Pick<FlyInput, 'forward' | 'right' | 'up'>, number]> = {
  KeyW: ['forward', 1], ArrowUp: ['forward', 1], KeyS: ['forward', -1], ArrowDown: ['forward', -1],
  KeyD: ['right', 1], ArrowRight: ['right', 1], KeyA: ['right', -1], ArrowLeft: ['right', -1],
  KeyE: ['up', 1], KeyQ: ['up', -1],
};

export class FlyControls {
  readonly settings: FlySettings = { ...DEFAULT_FLY };
  /** the scene's walkable region (scene.json "walkable"); null: walk mode walks anywhere */
  walkable: WalkableGrid | null = null;
  /** called after the mode changes (G or setMode) */
  onModeChange: ((mode: MoveMode) => void) | null = null;
  private moveMode: MoveMode = 'fly';
  private readonly held = new Set<string>();
  private lookX = 0;
  private lookY = 0;
  private fast = false;
  private dragging: number | null = null;
  private last: { x: number; y: number } | null = null;
  private readonly touches = new Map<number, { x: number; y: number }>();
  private touchMove = { forward: 0, right: 0, up: 0 };
  private readonly cleanup: (() => void)[] = [];

  constructor(
    private readonly element: HTMLElement,
    private readonly getPose: () => CameraPose,
    private readonly setPose: (pose: CameraPose) => void,
  ) {
    const on = <K extends keyof HTMLElementEventMap>(target: HTMLElement | Window, type: K, fn: (e: HTMLElementEventMap[K]) => void, opts?: AddEventListenerOptions) => {
      target.addEventListener(type, fn as EventListener, opts);
      this.cleanup.push(() => target.removeEventListener(type, fn as EventListener, opts));
    };
    on(window, 'keydown', (e) => {
      if (e.target instanceof HTMLInputElement || e.target instanceof HTMLTextAreaElement || e.target instanceof HTMLSelectElement) return;
      this.fast = e.shiftKey;
      if (e.code === 'KeyG' && !e.repeat) this.setMode(this.moveMode === 'fly' ? 'walk' : 'fly');
      if (KEYS[e.code]) {
        this.held.add(e.code);
        e.preventDefault();
      }
    });
    on(window, 'keyup', (e) => {
      this.fast = e.shiftKey;
      this.held.delete(e.code);
    });
    on(window, 'blur', () => this.held.clear());
    on(element, 'pointerdown', (e) => {
      if (e.pointerType === 'touch') {
        this.touches.set(e.pointerId, { x: e.clientX, y: e.clientY });
      } else if (e.button === 0) {
        this.dragging = e.pointerId;
        this.last = { x: e.clientX, y: e.clientY };
      }
      element.setPointerCapture?.(e.pointerId);
      element.focus?.();
    });
    on(element, 'pointermove', (e) => {
      if (e.pointerType === 'touch') return this.touchMoved(e);
      // under pointer lock only movementX/Y move; otherwise client positions (movementX is unreliable across browsers)
      if (document.pointerLockElement === element) {
        this.lookX += e.movementX;
        this.lookY += e.movementY;
      } else if (this.dragging === e.pointerId && this.last) {
        this.lookX += e.clientX - this.last.x;
        this.lookY += e.clientY - this.last.y;
      }
      this.last = { x: e.clientX, y: e.clientY };
    });
    const release = (e: PointerEvent) => {
      this.touches.delete(e.pointerId);
      if (this.dragging === e.pointerId) this.dragging = null;
    };
    on(element, 'pointerup', release);
    on(element, 'pointercancel', release);
    on(element, 'dblclick', () => void element.requestPointerLock?.()?.catch?.(() => undefined));
    on(element, 'wheel', (e) => {
      e.preventDefault();
      this.settings.speed = Math.max(MIN_SPEED, Math.min(MAX_SPEED, this.settings.speed * Math.pow(1.1, -e.deltaY / 100)));
    }, { passive: false });
    element.style.touchAction = 'none';
  }

  get mode(): MoveMode {
    return this.moveMode;
  }

  /** Walking starts over the nearest walkable cell at the capture eye height; flying starts where walking was. */
  setMode(mode: MoveMode): void {
    this.moveMode = mode;
    if (mode === 'walk') this.setPose(enterWalk(this.getPose(), this.walkable));
    this.onModeChange?.(mode);
  }

  private step(pose: CameraPose, input: FlyInput, dt: number): CameraPose {
    return this.moveMode === 'walk' ? walkStep(pose, input, dt, this.settings, this.walkable) : stepPose(pose, input, dt, this.settings);
  }

  /** Apply the input since the last call; true when the pose changed. */
  update(dt: number): boolean {
    const keys: FlyInput = { forward: 0, right: 0, up: 0, fast: this.fast, lookX: this.lookX, lookY: this.lookY };
    for (const code of this.held) {
      const [axis, sign] = KEYS[code];
      keys[axis] = Math.max(-1, Math.min(1, keys[axis] + sign));
    }
    // two-finger moves are distances already (speed x 1 s per 100 px of pinch), not velocities
    const touch: FlyInput = { ...this.touchMove, fast: false, lookX: 0, lookY: 0 };
    this.lookX = this.lookY = 0;
    this.touchMove = { forward: 0, right: 0, up: 0 };
    const keysMove = keys.forward !== 0 || keys.right !== 0 || keys.up !== 0 || keys.lookX !== 0 || keys.lookY !== 0;
    const touchMove = touch.forward !== 0 || touch.right !== 0 || touch.up !== 0;
    if (!keysMove && !touchMove) return false;
    let pose = this.getPose();
    if (keysMove) pose = this.step(pose, keys, dt);
    if (touchMove) pose = this.step(pose, touch, 1);
    this.setPose(pose);
    return true;
  }

  destroy(): void {
    for (const c of this.cleanup.splice(0)) c();
    if (document.pointerLockElement === this.element) document.exitPointerLock();
  }

  private touchMoved(e: PointerEvent): void {
    const prev = this.touches.get(e.pointerId);
    if (!prev) return;
    const points = [...this.touches.values()];
    if (this.touches.size === 1) {
      this.lookX -= e.clientX - prev.x; // drag the view (the world follows the finger)
      this.lookY -= e.clientY - prev.y;
    } else if (this.touches.size === 2) {
      const other = points.find((p) => p !== prev)!;
      const before = Math.hypot(prev.x - other.x, prev.y - other.y);
      const after = Math.hypot(e.clientX - other.x, e.clientY - other.y);
      // half the midpoint motion, since only one finger of the two moved
      this.touchMove.forward += (after - before) / 100;
      this.touchMove.right -= (e.clientX - prev.x) / 200;
      this.touchMove.up += (e.clientY - prev.y) / 200;
    }
    this.touches.set(e.pointerId, { x: e.clientX, y: e.clientY });
  }
}
