/**
 * The viewer page's VR parts: an "Enter VR" button, shown when `navigator.xr.isSessionSupported('immersive-vr')`
 * resolves true and the page runs the WebGL2 renderer; the walkthrough it starts; the scene's objects as
 * pickables for the controller ray (scene.json's bounds, then each object's Gaussians as they load); and a
 * handle for the browser tests (window.strata.viewer.xr).
 */
import type { CameraPose } from '../camera/camera';
import type { SplatData } from '../format/splats';
import { pick, pickBounds, type Aabb, type Pickable, type Ray } from '../edit/picking';
import type { Renderer } from '../render/choose-renderer';
import type { Scene } from '../scene/scene';
import { walkableGrid } from '../camera/walk';
import { XrWalkthrough, type XrFrameInfo, type XrSelectionListener } from './xr-walkthrough';

export interface XrHandle {
  /** resolves with whether immersive VR can start here (the button shows when true) */
  supported: Promise<boolean>;
  info(): XrFrameInfo | null;
  /** each eye's viewport read back from the XR layer on the next frame drawn with a fresh sort (RGBA base64, top row first) */
  readEyes(): Promise<{ eye: string; viewport: { x: number; y: number; width: number; height: number }; base64: string; view: number[]; projection: number[] }[]>;
  exit(): Promise<void>;
  /** every onSelect so far: object id (null: missed) and the ray */
  selections: { id: string | null; ray: Ray }[];
  /** the editing module's hook: replaced listeners get every select / drag / release */
  listener: XrSelectionListener;
}

export interface XrHost {
  /** where the button goes */
  panel: HTMLElement;
  renderer: Renderer;
  scene: Scene;
  /** the desktop camera the walkthrough starts from */
  pose: () => CameraPose;
}

export function mountXr(host: XrHost): XrHandle {
  const picker = new ScenePicker(host.scene);
  const button = Object.assign(document.createElement('button'), { id: 'enter-vr', type: 'button', textContent: 'Enter VR', hidden: true });
  const status = Object.assign(document.createElement('p'), { id: 'vr-status', className: 'hint', hidden: true });
  host.panel.append(button, status);
  let walk: XrWalkthrough | null = null;
  const handle: XrHandle = {
    supported: Promise.resolve(false),
    info: () => walk?.info ?? null,
    readEyes: async () => {
      if (!walk) throw new Error('no VR session');
      const eyes = await walk.readEyes();
      return eyes.map((e) => ({ eye: e.eye, viewport: e.viewport, base64: toBase64(e.rgba), view: e.view, projection: e.projection }));
    },
    exit: async () => walk?.end(),
    selections: [],
    listener: {},
  };
  const renderer = host.renderer.xr;
  if (!renderer || !navigator.xr) return handle;
  handle.supported = navigator.xr.isSessionSupported('immersive-vr').catch(() => false);
  void handle.supported.then((ok) => (button.hidden = !ok));
  button.addEventListener('click', async () => {
    if (walk) return void walk.end();
    button.disabled = true;
    try {
      walk = await XrWalkthrough.start(renderer, host.pose(), (ray) => picker.pick(ray));
      const walkable = host.scene.manifest?.walkable;
      walk.locomotion.walkable = walkable ? walkableGrid(walkable) : null;
      walk.listener = {
        onSelect: (id, ray, hit) => {
          handle.selections.push({ id, ray });
          handle.listener.onSelect?.(id, ray, hit);
        },
        onDrag: (id, ray) => handle.listener.onDrag?.(id, ray),
        onRelease: (id, ray) => handle.listener.onRelease?.(id, ray),
      };
      walk.onEnd = () => {
        walk = null;
        button.textContent = 'Enter VR';
        status.hidden = true;
      };
      button.textContent = 'Exit VR';
      status.textContent = 'In VR: left stick moves, right stick turns, trigger selects';
      status.hidden = false;
    } catch (err) {
      status.textContent = `VR could not start: ${(err as Error).message}`;
      status.hidden = false;
    } finally {
      button.disabled = false;
    }
  });
  return handle;
}

/**
 * The scene's objects as the picker sees them: transform and visibility live; bounds from scene.json's
 * local_aabb (grown to the Gaussians' 3-sigma reach once they load); the Gaussians once loaded (before
 * that a hit on the bounds counts).
 */
class ScenePicker {
  private readonly loaded = new Map<string, { splats: SplatData; bounds: Aabb }>();

  constructor(private readonly scene: Scene) {
    // chained, so the page's and the editor's handlers still run (set before load())
    const previous = scene.onFileLoaded;
    scene.onFileLoaded = (entry, splats, bytes) => {
      if (entry.kind === 'object') this.loaded.set(entry.id, { splats, bounds: union(this.manifestBounds(entry.id), pickBounds(splats)) });
      previous?.(entry, splats, bytes);
    };
  }

  pick(ray: Ray) {
    const objects: Pickable[] = [];
    for (const e of this.scene.entries) {
      if (e.kind !== 'object') continue;
      const l = this.loaded.get(e.id);
      const bounds = l?.bounds ?? this.manifestBounds(e.id);
      if (bounds) objects.push({ id: e.id, transform: e.transform, visible: e.visible, splats: l?.splats ?? null, bounds });
    }
    return pick(ray, objects);
  }

  private manifestBounds(id: string): Aabb | null {
    const o = this.scene.manifest?.objects.find((x) => x.id === id);
    return o ? { min: [...o.local_aabb.min], max: [...o.local_aabb.max] } : null;
  }
}

function union(a: Aabb | null, b: Aabb): Aabb {
  if (!a) return b;
  return { min: [0, 1, 2].map((k) => Math.min(a.min[k], b.min[k])) as Aabb['min'], max: [0, 1, 2].map((k) => Math.max(a.max[k], b.max[k])) as Aabb['max'] };
}

function toBase64(bytes: Uint8Array): string {
  let binary = '';
  for (let i = 0; i < bytes.length; i += 0x8000) binary += String.fromCharCode(...bytes.subarray(i, i + 0x8000));
  return btoa(binary);
}
