/**
 * Level of detail at run time: which level each layer / object draws (lod-select.ts, under the splat
 * budget, by screen-space size from where the camera is), the levels fetched coarse first (the scene's
 * coarsest levels come first, Scene.load; then one level finer at a time, nearest-looking first), and
 * every change of level blended so nothing pops: the new level fades in over the first half of
 * BLEND_MS while the old one stays, then the old one fades out (the models' `fade`, SPEC.md 6.2).
 * The blend's clock starts once the frames drawn hold the new level (WebGL2 waits for its worker's order).
 * Call step(now) before each frame (both renderers' onBeforeDraw); `settled` waits until every entry
 * draws its chosen level.
 */
import { selectLevels, type LodItem } from './lod-select';
import type { Scene, SceneEntry, SplatSource, Vec3 } from './scene';

export const BLEND_MS = 500;
const RESELECT_MS = 200;
const CONCURRENT_LEVELS = 3;
const MIN_DISTANCE = 0.1; // metres

export interface LodView {
  position: Vec3;
  /** focal length, pixels */
  focal: number;
}

interface Blend {
  from: number;
  to: number;
  start: number;
}

/** Metres from `p` to an entry: a layer at the geometric mean of its depth range, an object to its bounds. */
export function entryDistance(scene: Scene, e: SceneEntry, p: Vec3): number {
  if (e.kind === 'layer' && e.depthRange) {
    const near = Math.max(MIN_DISTANCE, e.depthRange[0]);
    const typical = Math.sqrt(near * Math.max(near, e.depthRange[1]));
    return Math.max(typical - Math.hypot(...p), 0.5 * near, MIN_DISTANCE);
  }
  const o = scene.manifest?.objects.find((x) => x.id === e.id);
  if (!o) return MIN_DISTANCE;
  const { min, max } = o.local_aabb;
  const t = e.transform;
  const centre = [0, 1, 2].map((a) => t.translation[a] + t.scale * (min[a] + max[a]) * 0.5); // rotation about the centre ignored: a bound
  const radius = 0.5 * t.scale * Math.hypot(max[0] - min[0], max[1] - min[1], max[2] - min[2]);
  return Math.max(Math.hypot(p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]) - radius, MIN_DISTANCE);
}

export class LodStreamer {
  /** the level each entry with levels should draw (by entry id), from the last selection */
  readonly targets = new Map<string, number>();
  /** Gaussians the last selection draws */
  selected = 0;
  private readonly blends = new Map<string, Blend>();
  private loading = 0;
  private lastSelect = -Infinity;
  private waiters: (() => void)[] = [];

  constructor(
    private readonly scene: Scene,
    private readonly loader: SplatSource,
    public budget: number,
    private readonly view: () => LodView,
    private readonly sink: { setFade?(index: number, fade: number): void; requestFrame(): void; drawsShown?(): boolean },
  ) {}

  get active(): boolean {
    return this.scene.entries.some((e) => e.levels);
  }

  /** Choose levels again at the next step (a new budget). */
  reselect(): void {
    if (this.active) this.select();
    this.sink.requestFrame();
  }

  /** Resolves once every entry draws its chosen level (nothing loading or blending). */
  settled(): Promise<void> {
    if (this.isSettled()) return Promise.resolve();
    this.sink.requestFrame();
    return new Promise((resolve) => this.waiters.push(resolve));
  }

  /** Re-select, start loads and blends, advance blends. Returns true while a blend needs more frames. */
  step(now: number): boolean {
    if (!this.active) return this.resolveIfSettled();
    if (now - this.lastSelect >= RESELECT_MS) {
      this.lastSelect = now;
      this.select();
    }
    for (const e of this.scene.entries) if (e.levels && !this.blends.has(e.id)) this.advance(e, now);
    for (const [id, b] of this.blends) this.blendStep(id, b, now);
    const blending = this.blends.size > 0;
    if (blending) this.sink.requestFrame();
    this.resolveIfSettled();
    return blending;
  }

  private select(): void {
    const { position, focal } = this.view();
    const entries = this.scene.entries.filter((e) => e.levels || e.status === 'ready');
    const items: LodItem[] = entries.map((e) => {
      const visible = e.visible;
      if (!e.levels) return { counts: [e.splatsLoaded], sizes: [0], distance: 1, visible };
      const levels = e.levels.filter((l) => l.status !== 'failed' || l === e.levels![e.levels!.length - 1]);
      return { counts: levels.map((l) => l.splats), sizes: levels.map((l) => l.size * e.transform.scale), distance: entryDistance(this.scene, e, position), visible };
    });
    const { levels, splats } = selectLevels(items, this.budget, focal);
    this.selected = splats;
    entries.forEach((e, i) => {
      if (!e.levels) return;
      // levels[i] indexes the non-failed levels: map back
      const usable = e.levels.map((l, k) => ({ l, k })).filter(({ l }) => l.status !== 'failed' || l === e.levels![e.levels!.length - 1]);
      this.targets.set(e.id, usable[levels[i]].k);
    });
  }

  /** One step towards the target: blend to a loaded level, or fetch the next finer one. */
  private advance(e: SceneEntry, now: number): void {
    const levels = e.levels!;
    const shown = levels.findIndex((l) => l.shown);
    const target = this.targets.get(e.id);
    if (shown < 0 || target === undefined || target === shown) return;
    let next = target;
    if (target < shown) {
      next = shown - 1;
      while (next > target && levels[next].status === 'failed') next--;
    }
    const l = levels[next];
    if (l.status === 'ready') return this.startBlend(e, shown, next, now);
    if (l.status === 'waiting' && this.loading < CONCURRENT_LEVELS) {
      this.loading++;
      void this.scene.loadLevel(this.loader, e, next).finally(() => {
        this.loading--;
        this.sink.requestFrame();
      });
    }
  }

  private startBlend(e: SceneEntry, from: number, to: number, now: number): void {
    const levels = e.levels!;
    levels[to].shown = true;
    levels[to].fade = 0;
    this.scene.applyModels(e);
    this.blends.set(e.id, { from, to, start: -1 }); // the clock starts once the new level is in the frames drawn
  }

  private blendStep(id: string, b: Blend, now: number): void {
    const e = this.scene.entries.find((x) => x.id === id);
    if (!e?.levels) return void this.blends.delete(id);
    if (b.start < 0) {
      if (this.sink.drawsShown && !this.sink.drawsShown()) return;
      b.start = now;
    }
    const u = Math.min(1, (now - b.start) / BLEND_MS);
    const [from, to] = [e.levels[b.from], e.levels[b.to]];
    if (u >= 1) {
      from.shown = false;
      from.fade = to.fade = 1;
      this.scene.applyModels(e);
      this.blends.delete(id);
      return;
    }
    // in, then out: the sum never dips below one full level's coverage
    to.fade = Math.min(1, 2 * u);
    from.fade = Math.min(1, 2 * (1 - u));
    if (this.sink.setFade) {
      this.sink.setFade(to.model, to.fade);
      this.sink.setFade(from.model, from.fade);
    } else this.scene.applyModels(e);
  }

  private isSettled(): boolean {
    if (this.loading > 0 || this.blends.size > 0) return false;
    return this.scene.entries.every((e) => {
      if (!e.levels) return e.status === 'ready' || e.status === 'failed';
      const shown = e.levels.findIndex((l) => l.shown);
      if (shown < 0) return e.status === 'failed';
      const target = this.targets.get(e.id);
      if (target === undefined) return false;
      if (target === shown) return true;
      // a finer level that failed to load is as far as it goes
      return target < shown && e.levels.slice(target, shown).every((l) => l.status === 'failed');
    });
  }

  private resolveIfSettled(): boolean {
    if (this.waiters.length && this.isSettled()) for (const w of this.waiters.splice(0)) w();
    return false;
  }
}
