/**
 * window.strata.viewer: what the browser tests and the bench read and drive (state, poses, frames,
 * pixels, visibility, the WebGPU projection, level of detail). Built by mountViewer from its parts.
 */
import type { CameraPose } from '../camera/camera';
import type { FlyControls, MoveMode } from '../camera/fly-controls';
import type { EditController } from '../edit/edit-controller';
import type { Renderer } from '../render/choose-renderer';
import { PROJECTED } from '../render/gpu-layout';
import type { LodStreamer } from '../scene/lod-stream';
import type { Scene } from '../scene/scene';
import type { XrHandle } from '../xr/xr-page';

export interface ViewerState {
  status: string;
  renderer: 'webgpu' | 'webgl2';
  pose: CameraPose;
  mode: MoveMode;
  walkable: boolean;
  splatsDrawn: number;
  splatsLoaded: number;
  fps: number;
  gpuPreprocessMs: number | null;
  gpuSortMs: number | null;
  gpuDrawMs: number | null;
  gpuFrameMs: number | null;
  error: string | null;
  /** the splat budget (?budget= or the device class's) */
  budget: number;
  /** Gaussians the level-of-detail selection draws (0 without levels) */
  lodSplats: number;
  /** per entry with levels: the level drawn (the finer one while blending) */
  levels: Record<string, number>;
  /** bytes fetched when the first frame with Gaussians was drawn (null: not yet), and so far */
  firstFrameBytes: number | null;
  bytesLoaded: number;
}

export interface ViewerHandle {
  state(): ViewerState;
  setPose(pose: CameraPose): Promise<{ splatsDrawn: number }>;
  /** fly (free) or walk (horizontal, inside scene.json "walkable" when the scene has it) */
  setMode(mode: MoveMode): Promise<{ splatsDrawn: number }>;
  frame(): Promise<{ splatsDrawn: number }>;
  readPixels(): Promise<{ width: number; height: number; base64: string; splatsDrawn: number }>;
  setVisible(id: string, visible: boolean): Promise<{ splatsDrawn: number }>;
  setBackground(rgb: [number, number, number]): void;
  /** a new splat budget: levels are chosen again (and streamed) for it; resolves once they are drawn */
  setBudget(budget: number): Promise<void>;
  /** resolves once every entry draws the level chosen for the current view */
  lodSettled(): Promise<void>;
  /** this frame's projected Gaussians, `index` counted over the files in scene order (layers, then objects) */
  projected(): Promise<ProjectedGaussian[]>;
  loaded: Promise<void>;
  /** the WebXR walkthrough (web/src/xr/) */
  xr: XrHandle;
  /** the editor, for scenes the server can edit (null otherwise) */
  editing: Promise<EditController | null>;
}

export interface ProjectedGaussian {
  index: number;
  mean: [number, number];
  conic: [number, number, number];
  extent: [number, number];
  opacity: number;
  color: [number, number, number];
}

export interface HandleParts {
  viewer: HTMLElement;
  errorBox: HTMLElement;
  renderer: Renderer;
  scene: Scene;
  lod: LodStreamer;
  controls: FlyControls;
  firstFrameBytes: () => number | null;
  setVisible: (id: string, visible: boolean) => void;
  loaded: Promise<void>;
  xr: XrHandle;
  editing: Promise<EditController | null>;
}

export function viewerHandle(p: HandleParts): ViewerHandle {
  const { renderer, scene, lod, controls } = p;
  const frame = async () => ({ splatsDrawn: (await renderer.nextFrame()).splatsDrawn });
  return {
    state: () => {
      const s = renderer.stats;
      const levels: Record<string, number> = {};
      for (const e of scene.entries) if (e.levels) levels[e.id] = e.levels.findIndex((l) => l.shown);
      return {
        status: p.viewer.dataset.state ?? '', renderer: renderer.kind, pose: renderer.cameraPose, mode: controls.mode, walkable: controls.walkable !== null,
        splatsDrawn: s.splatsDrawn, splatsLoaded: s.splatsLoaded, fps: s.fps, gpuPreprocessMs: s.preprocessMs, gpuSortMs: s.sortMs, gpuDrawMs: s.drawMs, gpuFrameMs: s.frameMs,
        error: p.errorBox.hidden ? null : p.errorBox.textContent,
        budget: lod.budget, lodSplats: lod.active ? lod.selected : 0, levels, firstFrameBytes: p.firstFrameBytes(), bytesLoaded: scene.progress.bytesLoaded,
      };
    },
    setPose: (pose) => {
      renderer.setPose(pose);
      return frame();
    },
    setMode: (mode) => {
      controls.setMode(mode);
      return frame();
    },
    frame,
    readPixels: async () => {
      const { width, height, rgba, splatsDrawn } = await renderer.readPixels();
      let binary = '';
      for (let i = 0; i < rgba.length; i += 0x8000) binary += String.fromCharCode(...rgba.subarray(i, i + 0x8000));
      return { width, height, base64: btoa(binary), splatsDrawn };
    },
    setVisible: (id, visible) => {
      p.setVisible(id, visible);
      return frame();
    },
    setBackground: (rgb) => renderer.setBackground(rgb),
    setBudget: (budget) => {
      lod.budget = budget;
      lod.reselect();
      return lod.settled();
    },
    lodSettled: () => lod.settled(),
    projected: () => projected(renderer, scene),
    loaded: p.loaded,
    editing: p.editing,
    xr: p.xr,
  };
}

async function projected(renderer: Renderer, scene: Scene): Promise<ProjectedGaussian[]> {
  if (!renderer.readProjected) throw new Error('projected() reads the WebGPU preprocess output; the WebGL2 path projects in its vertex shader');
  const { count, bytes } = await renderer.readProjected();
  const f = new Float32Array(bytes);
  const u = new Uint32Array(bytes);
  const stride = PROJECTED.size / 4;
  const o = Object.fromEntries(Object.entries(PROJECTED.offsets).map(([k, v]) => [k, v / 4]));
  // renderer index -> position in scene order
  const ranges = scene.entries.filter((e) => e.range).map((e) => ({ start: e.range!.start, count: e.range!.count, before: 0, e }));
  let before = 0;
  for (const e of scene.entries) {
    const r = ranges.find((x) => x.e === e);
    if (r) r.before = before;
    before += e.range?.count ?? e.splatsLoaded;
  }
  const out: ProjectedGaussian[] = [];
  for (let i = 0; i < count; i++) {
    const b = i * stride;
    const splat = u[b + o.splat];
    const r = ranges.find((x) => splat >= x.start && splat < x.start + x.count);
    if (!r) continue; // a coarser level's Gaussian (blending): not in scene order
    out.push({
      index: r.before + splat - r.start,
      mean: [f[b + o.mean], f[b + o.mean + 1]],
      conic: [f[b + o.conic], f[b + o.conic + 1], f[b + o.conic + 2]],
      extent: [f[b + o.extent], f[b + o.extent + 1]],
      opacity: f[b + o.opacity],
      color: [f[b + o.color], f[b + o.color + 1], f[b + o.color + 2]],
    });
  }
  return out.sort((a, b) => a.index - b.index);
}
