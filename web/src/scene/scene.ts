/**
 * A scene as the viewer holds it: layers and objects (from a scene.json bundle, or one loose splat file),
 * each one model (a matrix and a visibility flag) of the renderer. Files load in parallel through the
 * decode worker and go to the GPU as each one arrives, so the scene fills in progressively. Hiding a
 * layer or moving an object rewrites one model, never the splats.
 */
import { mat4, quat } from 'gl-matrix';
import type { CameraPose } from '../camera/camera';
import type { SceneManifest } from '../format/manifest';
import type { LoadProgress } from '../format/splat-loader';
import type { SplatData } from '../format/splats';

export type Vec3 = [number, number, number];
export type Quat = [number, number, number, number];

export interface Transform {
  translation: Vec3;
  /** unit quaternion xyzw */
  rotation: Quat;
  scale: number;
}

export interface SceneEntry {
  /** a shadow is an object's contact shadow (world-space splats; shown and hidden with its object) */
  kind: 'layer' | 'object' | 'shadow';
  id: string;
  name: string;
  url: string;
  /** the renderer's model index */
  model: number;
  visible: boolean;
  transform: Transform;
  /** from the manifest (0 when unknown, for a loose file) */
  expectedSplats: number;
  depthRange: [number, number] | null;
  /** the layer an object stands in */
  layer: string | null;
  /** a shadow's object */
  owner: string | null;
  status: 'waiting' | 'loading' | 'ready' | 'failed';
  bytesLoaded: number;
  bytesTotal: number;
  splatsLoaded: number;
  error: Error | null;
  /** where its Gaussians are in the renderer's buffer, once uploaded */
  range: { start: number; count: number } | null;
  /** its levels of detail (scene.json "lod", SPEC.md 6.2), [0] its own file; null: one file, always drawn */
  levels: EntryLevel[] | null;
}

/** One level of detail of an entry: its own model, shown (and faded) by scene/lod-stream.ts. */
export interface EntryLevel {
  url: string;
  model: number;
  splats: number;
  /** median largest standard deviation, metres (entry frame) */
  size: number;
  status: 'waiting' | 'loading' | 'ready' | 'failed';
  range: { start: number; count: number } | null;
  bytes: number;
  shown: boolean;
  /** opacity scale while blending (1 otherwise) */
  fade: number;
}

/** What the scene needs of the renderer (both renderers implement it). */
export interface SplatSink {
  setModel(index: number, matrix: ArrayLike<number>, visible: boolean, fade?: number): void;
  /** only the opacity scale of model `index` (level blends) */
  setFade?(index: number, fade: number): void;
  /** returns where the splats went in the renderer's one buffer of Gaussians */
  upload(splats: SplatData, model: number): { start: number; count: number };
  /** the Gaussians of `range` (an upload's answer) are no longer shown: the renderer may reclaim them */
  release?(range: { start: number; count: number }): void;
}

/** What the scene needs of the loader (SplatLoader implements it). */
export interface SplatSource {
  loadUrl(url: string, onProgress?: (p: LoadProgress) => void): Promise<{ splats: SplatData; bytes: number }>;
}

export interface SceneProgress {
  bytesLoaded: number;
  /** sum of the sizes known so far */
  bytesTotal: number;
  splatsLoaded: number;
  /** from the manifest; 0 for a loose file until it arrives */
  splatsExpected: number;
  filesDone: number;
  files: number;
  /** 0..1: each file's downloaded fraction (1 once decoded or failed), weighted by its expected splats */
  fraction: number;
}

/** The entry id of an object's contact shadow (object ids never hold '/'). */
export const shadowId = (objectId: string) => `${objectId}/shadow`;

export const IDENTITY: Transform = { translation: [0, 0, 0], rotation: [0, 0, 0, 1], scale: 1 };
const CONCURRENT_FILES = 3;

/** Model -> world matrix (column-major 4x4) of x' = s R x + t, as strata/bundle/scene_bundle.py applies it
 * (the rotation normalised here; a zero quaternion is no turn). */
export function transformMatrix(t: Transform): Float32Array {
  const q = quat.normalize([0, 0, 0, 0], t.rotation);
  return mat4.fromRotationTranslationScale(new Float32Array(16), q, t.translation, [t.scale, t.scale, t.scale]) as Float32Array;
}

function entry(kind: SceneEntry['kind'], id: string, name: string, url: string, model: number, partial: Partial<SceneEntry> = {}): SceneEntry {
  return {
    kind, id, name, url, model, visible: true, transform: IDENTITY, expectedSplats: 0, depthRange: null, layer: null, owner: null,
    status: 'waiting', bytesLoaded: 0, bytesTotal: 0, splatsLoaded: 0, error: null, range: null, levels: null, ...partial,
  };
}

type Lod = { splat_size: number; levels: { file: string; splat_count: number; splat_size: number }[] } | undefined;

/** An entry's levels from its manifest "lod": level 0 is its own file and model, coarser ones get models from `next`. */
function levelsOf(e: SceneEntry, lod: Lod, folder: string, next: () => number): EntryLevel[] | null {
  if (!lod) return null;
  const level = (url: string, model: number, splats: number, size: number): EntryLevel => ({ url, model, splats, size, status: 'waiting', range: null, bytes: 0, shown: false, fade: 1 });
  return [level(e.url, e.model, e.expectedSplats, lod.splat_size), ...lod.levels.map((l) => level(folder + l.file, next(), l.splat_count, l.splat_size))];
}

function fileFraction(e: SceneEntry): number {
  if (e.status === 'ready' || e.status === 'failed') return 1;
  // the last few per cent wait for the decode
  return e.bytesTotal > 0 ? 0.95 * Math.min(1, e.bytesLoaded / e.bytesTotal) : 0;
}

export class Scene {
  readonly entries: SceneEntry[];
  onChange: ((scene: Scene) => void) | null = null;
  /** each file's decoded splats, after they went to the GPU (the page's file summary) */
  onFileLoaded: ((entry: SceneEntry, splats: SplatData, bytes: number) => void) | null = null;
  /** where the capture camera stood: the origin, looking down -Z (SPEC.md section 1) */
  readonly capturePose: CameraPose = { position: [0, 0, 0], yaw: 0, pitch: 0, fovY: 60 };
  /** the scene.json it was made from (null for a loose file): support planes and bounds for editing */
  manifest: SceneManifest | null = null;

  private constructor(
    readonly title: string,
    entries: SceneEntry[],
    private readonly sink: SplatSink,
  ) {
    this.entries = entries;
    for (const e of entries) this.applyModels(e);
  }

  /** The renderer's models of `e`: its one model, or each level's (shown only while selected or blending). */
  applyModels(e: SceneEntry): void {
    const m = transformMatrix(e.transform);
    if (!e.levels) return this.sink.setModel(e.model, m, e.visible);
    for (const l of e.levels) this.sink.setModel(l.model, m, e.visible && l.shown, l.fade);
  }

  /** Drop `e`'s levels (a rewritten file): every level model hidden, their Gaussians released. */
  private dropLevels(e: SceneEntry): void {
    for (const l of e.levels ?? []) {
      this.sink.setModel(l.model, transformMatrix(e.transform), false);
      if (l.range && l.range !== e.range) this.sink.release?.(l.range);
    }
    e.levels = null;
  }

  /** A bundle: `base` is the URL of the folder holding scene.json (files are relative to it). */
  static fromManifest(manifest: SceneManifest, base: string, sink: SplatSink): Scene {
    const folder = base.endsWith('/') ? base : `${base}/`;
    const layers = [...manifest.layers].sort((a, b) => a.order - b.order);
    const entries = [
      ...layers.map((l, i) => entry('layer', l.id, l.name, folder + l.file, i, { visible: l.visible ?? true, expectedSplats: l.splat_count, depthRange: l.depth_range })),
      ...manifest.objects.map((o, i) => entry('object', o.id, o.label, folder + o.file, layers.length + i, {
        visible: o.visible ?? true, expectedSplats: o.splat_count, layer: o.layer,
        transform: { translation: [...o.transform.translation], rotation: [...o.transform.rotation], scale: o.transform.scale },
      })),
    ];
    for (const o of manifest.objects) {
      if (o.shadow) entries.push(entry('shadow', shadowId(o.id), `${o.label} (shadow)`, folder + o.shadow.file, entries.length, { visible: o.visible ?? true, expectedSplats: o.shadow.splat_count, layer: o.layer, owner: o.id }));
    }
    let model = entries.length;
    const lods: Lod[] = [...layers.map((l) => l.lod), ...manifest.objects.map((o) => o.lod)];
    lods.forEach((lod, i) => (entries[i].levels = levelsOf(entries[i], lod, folder, () => model++)));
    const scene = new Scene(manifest.prompt || manifest.scene_id, entries, sink);
    scene.manifest = manifest;
    return scene;
  }

  /** One loose .spz / .ply / .splat file. */
  static fromFile(url: string, sink: SplatSink): Scene {
    const name = decodeURIComponent(new URL(url, 'http://x/').pathname.split('/').pop() || url);
    return new Scene(name, [entry('layer', 'file', name, url, 0)], sink);
  }

  get progress(): SceneProgress {
    const sum = (f: (e: SceneEntry) => number) => this.entries.reduce((s, e) => s + f(e), 0);
    return {
      bytesLoaded: sum((e) => e.bytesLoaded),
      bytesTotal: sum((e) => e.bytesTotal),
      splatsLoaded: sum((e) => e.splatsLoaded),
      splatsExpected: sum((e) => Math.max(e.expectedSplats, e.splatsLoaded)),
      filesDone: this.entries.filter((e) => e.status === 'ready' || e.status === 'failed').length,
      files: this.entries.length,
      fraction: this.entries.length === 0 ? 1 : sum((e) => (e.expectedSplats || 1) * fileFraction(e)) / sum((e) => e.expectedSplats || 1),
    };
  }

  get failures(): SceneEntry[] {
    return this.entries.filter((e) => e.status === 'failed');
  }

  find(id: string): SceneEntry {
    const e = this.entries.find((x) => x.id === id);
    if (!e) throw new Error(`no layer or object '${id}'`);
    return e;
  }

  /** Load every file (a few at a time), uploading each as it arrives. Resolves when all are done or failed. */
  async load(loader: SplatSource): Promise<void> {
    // an entry with levels of detail starts with its coarsest (scene/lod-stream.ts streams the rest)
    const queue = this.entries.map((e) => (e.levels ? () => this.loadLevel(loader, e, e.levels!.length - 1) : () => this.loadEntry(loader, e)));
    const worker = async () => {
      for (let job = queue.shift(); job; job = queue.shift()) await job();
    };
    await Promise.all(Array.from({ length: Math.min(CONCURRENT_FILES, queue.length) }, worker));
  }

  /** Show / hide a layer, an object (with its shadow, unless `withShadow` is false) or only a shadow. */
  setVisible(id: string, visible: boolean, withShadow = true): void {
    this.find(id);
    for (const e of this.entries) {
      if (e.id !== id && !(withShadow && e.owner === id)) continue;
      e.visible = visible;
      this.applyModels(e);
    }
    this.onChange?.(this);
  }

  setTransform(id: string, transform: Transform): void {
    const e = this.find(id);
    e.transform = transform;
    this.applyModels(e);
    this.onChange?.(this);
  }

  /** A layer or object a new revision brought (edit/scene-sync.ts): a fresh model, loaded by the caller. */
  addEntry(kind: SceneEntry['kind'], id: string, name: string, url: string, partial: Partial<SceneEntry> = {}): SceneEntry {
    const e = entry(kind, id, name, url, this.nextModel(), partial);
    this.entries.push(e);
    this.sink.setModel(e.model, transformMatrix(e.transform), e.visible);
    this.onChange?.(this);
    return e;
  }

  /** Load one entry's file (addEntry's, or a retry). */
  loadOne(loader: SplatSource, id: string): Promise<void> {
    return this.loadEntry(loader, this.find(id));
  }

  /**
   * A file a new revision rewrote (or renamed): its splats load into a fresh model and the old model is
   * hidden in the same step, so the entry never shows twice or not at all; the old splats are released to
   * the renderer, which reclaims them. Rejects, keeping the old file shown, if it fails.
   */
  async replaceFile(loader: SplatSource, id: string, url: string): Promise<void> {
    const e = this.find(id);
    const { splats, bytes } = await loader.loadUrl(url);
    const model = this.nextModel();
    this.sink.setModel(model, transformMatrix(e.transform), e.visible);
    const range = this.sink.upload(splats, model);
    this.dropLevels(e); // the new file has no levels here (a revision's rewrite is drawn whole)
    this.sink.setModel(e.model, transformMatrix(e.transform), false);
    if (e.range) this.sink.release?.(e.range);
    Object.assign(e, { model, url, range, bytesLoaded: bytes, bytesTotal: bytes, splatsLoaded: splats.count, status: 'ready', error: null });
    this.onFileLoaded?.(e, splats, bytes);
    this.onChange?.(this);
  }

  /** An entry a new revision dropped: hidden, out of the scene, its Gaussians released to the renderer. */
  removeEntry(id: string): void {
    const e = this.find(id);
    this.dropLevels(e);
    this.sink.setModel(e.model, transformMatrix(e.transform), false);
    if (e.range) this.sink.release?.(e.range);
    this.entries.splice(this.entries.indexOf(e), 1);
    this.onChange?.(this);
  }

  private nextModel(): number {
    return this.entries.reduce((m, e) => Math.max(m, e.model + 1, ...(e.levels ?? []).map((l) => l.model + 1)), 0);
  }

  /**
   * Load level `k` of an entry with levels: uploaded to its own model, hidden, unless the entry shows no
   * level yet (then it shows at once: the scene appears as its coarsest levels arrive).
   */
  async loadLevel(loader: SplatSource, e: SceneEntry, k: number): Promise<void> {
    const l = e.levels?.[k];
    if (!l || l.status !== 'waiting') return;
    l.status = 'loading';
    if (e.status === 'waiting') e.status = 'loading';
    this.onChange?.(this);
    let before = 0;
    try {
      const { splats, bytes } = await loader.loadUrl(l.url, (p) => {
        e.bytesLoaded += p.loaded - before;
        before = p.loaded;
        e.bytesTotal = Math.max(e.bytesTotal, e.bytesLoaded);
        this.onChange?.(this);
      });
      if (e.levels?.[k] !== l) return; // a revision replaced the file meanwhile
      l.range = this.sink.upload(splats, l.model);
      if (k === 0) e.range = l.range;
      l.bytes = bytes;
      l.status = 'ready';
      e.bytesLoaded += bytes - before;
      e.bytesTotal = Math.max(e.bytesTotal, e.bytesLoaded);
      e.splatsLoaded += splats.count;
      const finest = e.levels.findIndex((x) => x.status === 'ready') === k;
      if (!e.levels.some((x) => x.shown)) {
        l.shown = true;
        l.fade = 1;
        this.applyModels(e);
      }
      e.status = 'ready';
      if (finest) this.onFileLoaded?.(e, splats, bytes); // picking and summaries get the finest level there is
    } catch (err) {
      l.status = 'failed';
      if (!e.levels?.some((x) => x.status === 'ready')) {
        e.status = 'failed';
        e.error = err as Error;
      }
    }
    this.onChange?.(this);
  }

  private async loadEntry(loader: SplatSource, e: SceneEntry): Promise<void> {
    e.status = 'loading';
    this.onChange?.(this);
    try {
      const { splats, bytes } = await loader.loadUrl(e.url, (p) => {
        e.bytesLoaded = p.loaded;
        e.bytesTotal = Math.max(p.total, p.loaded);
        this.onChange?.(this);
      });
      e.range = this.sink.upload(splats, e.model);
      e.bytesLoaded = e.bytesTotal = bytes;
      e.splatsLoaded = splats.count;
      e.status = 'ready';
      this.onFileLoaded?.(e, splats, bytes);
    } catch (err) {
      e.status = 'failed';
      e.error = err as Error;
    }
    this.onChange?.(this);
  }
}
