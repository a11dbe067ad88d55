/**
 * The 3D viewer page: a full-window canvas, a progress bar (bytes and splats), the layer and object
 * panel, a stats overlay, and an error panel in plain words. Opens a bundle (/scenes/<id>) or one
 * loose file (?url=…). `#cam=…` sets the start view and follows the camera; `ui=0` hides every overlay.
 * Exposes window.strata.viewer for the browser tests.
 */
import type { CameraPose } from '../camera/camera';
import { FlyControls, type MoveMode } from '../camera/fly-controls';
import { walkableGrid } from '../camera/walk';
import { framingPose } from '../camera/framing';
import { FragmentWriter, readViewFragment } from '../camera/view-fragment';
import { parseManifest } from '../format/manifest';
import { LoadError, SplatLoader } from '../format/splat-loader';
import type { SplatData } from '../format/splats';
import { PROJECTED } from '../render/gpu-layout';
import { createRenderer, requestedRenderer, type AnyRenderer, type ChosenRenderer } from '../render/choose-renderer';
import { SplatRenderer } from '../render/renderer';
import { mountXr, type XrHandle } from '../xr/xr-page';
import { Scene, type SceneEntry } from '../scene/scene';
import { EditController } from '../edit/edit-controller';
import { api, ServerError } from './api';
import { explain } from './explain';
import { factList, summaryFacts } from './file-summary';

export type ViewerSource = { kind: 'scene'; id: string } | { kind: 'url'; url: string };

export interface ViewerHandle {
  state(): { status: string; renderer: 'webgpu' | 'webgl2'; pose: CameraPose; mode: MoveMode; walkable: boolean; splatsDrawn: number; splatsLoaded: number; fps: number; gpuPreprocessMs: number | null; gpuSortMs: number | null; gpuDrawMs: number | null; gpuFrameMs: number | null; error: string | null };
  setPose(pose: CameraPose): Promise<{ splatsDrawn: number }>;
  /** fly (free) or walk (horizontal, inside scene.json "walkable" when the scene has it) */
  setMode(mode: MoveMode): Promise<{ splatsDrawn: number }>;
  frame(): Promise<{ splatsDrawn: number }>;
  readPixels(): Promise<{ width: number; height: number; base64: string; splatsDrawn: number }>;
  setVisible(id: string, visible: boolean): Promise<{ splatsDrawn: number }>;
  setBackground(rgb: [number, number, number]): void;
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

const $ = <T extends HTMLElement>(root: ParentNode, sel: string) => root.querySelector(sel) as T;
const fmtBytes = (b: number) => (b >= 2 ** 20 ? `${(b / 2 ** 20).toFixed(1)} MiB` : `${(b / 1024).toFixed(1)} KiB`);

export async function mountViewer(root: HTMLElement, source: ViewerSource, loader: SplatLoader): Promise<ViewerHandle | null> {
  const fragment = readViewFragment(location.hash);
  document.body.classList.add('viewing');
  root.innerHTML = `
    <div class="viewer" data-state="starting">
      <canvas id="view" tabindex="0" aria-label="3D view: drag to look, WASD to move, Q / E down / up, wheel for speed"></canvas>
      <div class="overlay" ${fragment.showUi ? '' : 'hidden'}>
        <div class="panel load" id="load"><progress id="load-progress" max="1" value="0"></progress><span id="load-text">Starting…</span></div>
        <aside class="panel side">
          <h2 id="viewer-title"></h2>
          <p class="hint"><a href="/">Strata</a> · drag to look · WASD move · Q/E down/up · shift faster · wheel speed · G walk / fly</p>
          <section id="layer-panel" hidden><h3>Layers</h3><ul id="layers" class="toggles"></ul></section>
          <section id="object-panel" hidden><h3>Objects</h3><ul id="objects" class="toggles"></ul></section>
          <section id="summary" hidden><h3>File</h3><dl id="summary-facts"></dl></section>
          <button id="walk-mode" type="button" aria-pressed="false" title="G: walk on the floor inside the walkable region, or fly freely">Walk</button>
          <button id="reset-view" type="button">Reset to capture point</button>
        </aside>
        <div class="panel stats" id="stats"></div>
      </div>
      <section id="viewer-error" class="panel error" role="alert" hidden></section>
    </div>`;
  const viewer = $<HTMLElement>(root, '.viewer');
  const canvas = $<HTMLCanvasElement>(root, '#view');
  const errorBox = $<HTMLElement>(root, '#viewer-error');
  const title = $<HTMLElement>(root, '#viewer-title');
  const showError = (heading: string, detail: string, kind: string) => {
    errorBox.replaceChildren(Object.assign(document.createElement('h2'), { textContent: heading }), Object.assign(document.createElement('p'), { textContent: detail }));
    errorBox.dataset.kind = kind;
    errorBox.hidden = false;
    viewer.dataset.state = 'error';
  };
  const fail = (err: unknown) => {
    const e = err instanceof MissingBundle ? { title: err.title, detail: err.message, kind: 'network' } : explain(err);
    showError(e.title, e.detail, e.kind);
    // nothing to look at: only the title and the message stay
    for (const sel of ['#load', '#stats', '#reset-view', '#walk-mode', '.hint']) $<HTMLElement>(root, sel).hidden = true;
  };

  title.textContent = source.kind === 'url' ? decodeURIComponent(source.url.split('/').pop() || source.url) : source.id;
  let renderer: AnyRenderer;
  let chosen: ChosenRenderer;
  try {
    chosen = await createRenderer(canvas, requestedRenderer(location.search), { budget: budgetParam(location.search) });
    renderer = chosen.renderer;
  } catch (err) {
    fail(err);
    if (source.kind === 'scene') void showPanorama(root, source.id);
    return null;
  }
  renderer.onError = (message) => showError('The 3D renderer failed', `${message.split('\n')[0]}. This is a bug in Strata or the GPU ran out of memory; reload to try again.`, 'internal');
  if (renderer instanceof SplatRenderer) {
    renderer.device.lost.then((info) => {
      if (info.reason !== 'destroyed') showError('The graphics device was lost', `${info.message || 'the GPU stopped responding'}. Reload the page to start again.`, 'webgpu');
    });
  }
  showRendererPath(root, chosen);

  // the bundle (scene.json) or the loose file
  let scene: Scene;
  try {
    scene = source.kind === 'scene' ? await openBundle(source.id, renderer, title) : Scene.fromFile(source.url, renderer);
  } catch (err) {
    fail(err);
    renderer.destroy();
    if (source.kind === 'scene' && err instanceof MissingBundle) void showPanorama(root, source.id);
    return null;
  }
  if (source.kind === 'scene') title.textContent = scene.title;
  // one allocation instead of a copy per arriving file
  if (renderer instanceof SplatRenderer) renderer.store.reserve(scene.progress.splatsExpected, 0);
  else renderer.reserve(scene.progress.splatsExpected, 0);

  let home = scene.capturePose; // the reset button's view
  renderer.setPose(fragment.pose ?? home);
  let moved = fragment.pose !== null;
  const writer = new FragmentWriter();
  const controls = new FlyControls(canvas, () => renderer.cameraPose, (pose) => {
    moved = true;
    renderer.setPose(pose);
    writer.write(pose);
  });
  renderer.onTick = (dt) => controls.update(dt);
  const walkButton = $<HTMLButtonElement>(root, '#walk-mode');
  const walkable = scene.manifest?.walkable;
  if (walkable) {
    controls.walkable = walkableGrid(walkable); // validated with the manifest
    walkButton.title = `G: walk inside the ${walkable.area_m2.toFixed(1)} m² where one can stand, or fly freely${walkable.note ? ` (${walkable.note})` : ''}`;
  }
  controls.onModeChange = (mode) => {
    walkButton.setAttribute('aria-pressed', String(mode === 'walk'));
    walkButton.textContent = mode === 'walk' ? 'Fly' : 'Walk';
  };
  walkButton.onclick = () => controls.setMode(controls.mode === 'walk' ? 'fly' : 'walk');
  // a pasted / edited #cam=… or ui= applies at once (our own replaceState writes fire no hashchange)
  const onHash = () => {
    const next = readViewFragment(location.hash);
    if (next.pose) {
      moved = true;
      renderer.setPose(next.pose);
    }
    $<HTMLElement>(root, '.overlay').hidden = !next.showUi;
  };
  window.addEventListener('hashchange', onHash);
  $<HTMLButtonElement>(root, '#reset-view').onclick = () => {
    renderer.setPose(home);
    writer.write(home);
  };

  buildToggles(root, scene, renderer);
  const progress = () => {
    const p = scene.progress;
    const bar = $<HTMLProgressElement>(root, '#load-progress');
    bar.max = 1;
    bar.value = p.fraction;
    const bytes = p.bytesTotal ? `${fmtBytes(p.bytesLoaded)} of ${fmtBytes(p.bytesTotal)}` : fmtBytes(p.bytesLoaded);
    const splats = p.splatsExpected ? `${p.splatsLoaded.toLocaleString('en')} of ${p.splatsExpected.toLocaleString('en')} splats` : `${p.splatsLoaded.toLocaleString('en')} splats`;
    $<HTMLElement>(root, '#load-text').textContent = `${bytes} · ${splats} · ${p.filesDone} / ${p.files} files`;
    for (const e of scene.entries) {
      const li = root.querySelector<HTMLElement>(`li[data-id="${CSS.escape(e.id)}"]`);
      if (li) li.dataset.status = e.status;
    }
  };
  scene.onChange = progress;
  if (source.kind === 'url') {
    scene.onFileLoaded = (_e, splats, bytes) => {
      fillSummary(root, splats, bytes);
      home = framingPose(splats.positions, splats.count);
      if (!moved) renderer.setPose(home);
    };
  }
  // VR before editing: both chain scene.onFileLoaded, and the editor restores its predecessor when it turns itself off
  const xr = mountXr({ panel: $<HTMLElement>(root, 'aside.panel.side'), renderer, scene, pose: () => renderer.cameraPose });
  const editing = startEditing(source, viewer, canvas, scene, loader, renderer);
  void editing.then((e) => e && (xr.listener = e.rayListener())); // the VR controller ray drags objects as the mouse does
  viewer.dataset.state = 'loading';
  const loaded = scene.load(loader).then(() => {
    progress();
    const failed = scene.failures;
    if (failed.length > 0) {
      const first = explain(failed[0].error);
      const names = failed.map((e) => `${e.kind} '${e.name}'`).join(', ');
      showError(
        failed.length === scene.entries.length ? first.title : `${failed.length} of ${scene.entries.length} files could not be loaded`,
        failed.length === scene.entries.length ? `${names}: ${first.detail}` : `${names}: ${first.title.toLowerCase()}. ${first.detail}`,
        first.kind,
      );
    } else {
      viewer.dataset.state = 'ready';
      $<HTMLElement>(root, '#load').hidden = true;
    }
  });

  const stats = $<HTMLElement>(root, '#stats');
  const statsTimer = setInterval(() => {
    const s = renderer.stats;
    const sort = s.sortMs !== null ? ` · sort ${s.sortMs.toFixed(1)} ms` : '';
    const path = chosen.kind === 'webgpu' ? 'WebGPU' : 'WebGL2';
    stats.textContent = `${path} · ${s.fps} fps · ${s.splatsDrawn.toLocaleString('en')} of ${s.splatsLoaded.toLocaleString('en')} splats drawn${sort}`;
  }, 500);
  window.addEventListener('pagehide', () => {
    clearInterval(statsTimer);
    window.removeEventListener('hashchange', onHash);
    writer.flush();
    controls.destroy();
    void editing.then((e) => e?.destroy());
    renderer.destroy();
  }, { once: true });

  const frame = async () => ({ splatsDrawn: (await renderer.nextFrame()).splatsDrawn });
  return {
    state: () => ({
      status: viewer.dataset.state ?? '',
      renderer: chosen.kind,
      pose: renderer.cameraPose,
      mode: controls.mode,
      walkable: controls.walkable !== null,
      splatsDrawn: renderer.stats.splatsDrawn,
      splatsLoaded: renderer.stats.splatsLoaded,
      fps: renderer.stats.fps,
      gpuPreprocessMs: renderer.stats.preprocessMs,
      gpuSortMs: renderer.stats.sortMs,
      gpuDrawMs: renderer.stats.drawMs,
      gpuFrameMs: renderer.stats.frameMs,
      error: errorBox.hidden ? null : errorBox.textContent,
    }),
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
      scene.setVisible(id, visible);
      const box = root.querySelector<HTMLInputElement>(`li[data-id="${CSS.escape(id)}"] input`);
      if (box) box.checked = visible;
      return frame();
    },
    setBackground: (rgb) => renderer.setBackground(rgb),
    projected: async () => {
      if (!(renderer instanceof SplatRenderer)) throw new Error('projected() reads the WebGPU preprocess output; the WebGL2 path projects in its vertex shader');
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
        before += e.splatsLoaded;
      }
      const out: ProjectedGaussian[] = [];
      for (let i = 0; i < count; i++) {
        const b = i * stride;
        const splat = u[b + o.splat];
        const r = ranges.find((x) => splat >= x.start && splat < x.start + x.count)!;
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
    },
    loaded,
    editing,
    xr,
  };
}

// --- the renderer path (render/choose-renderer.ts) ---

/** `?budget=N`: the WebGL2 path's splat budget (splat-budget.ts); absent: the default */
function budgetParam(search: string): number | undefined {
  const raw = new URLSearchParams(search).get('budget');
  if (raw === null) return undefined;
  const n = Number(raw);
  if (!Number.isInteger(n) || n < 1) throw new Error(`budget=${raw} is not a splat count: use a whole number of at least 1`);
  return n;
}

/** Say which renderer draws (and why WebGL2, when it was not asked for) in the side panel. */
function showRendererPath(root: HTMLElement, chosen: ChosenRenderer): void {
  const viewer = $<HTMLElement>(root, '.viewer');
  viewer.dataset.renderer = chosen.kind;
  const line = Object.assign(document.createElement('p'), { id: 'renderer-path', className: 'hint' });
  line.textContent = chosen.kind === 'webgpu' ? 'Drawn with WebGPU' : `Drawn with WebGL2${chosen.reason ? ` (${chosen.reason})` : ''}`;
  $<HTMLElement>(root, 'aside.panel.side').append(line);
}

/** Editing (web/src/edit/): scenes the server can edit, set up before the files load so picking gets their splats. */
function startEditing(source: ViewerSource, viewer: HTMLElement, canvas: HTMLCanvasElement, scene: Scene, loader: SplatLoader, renderer: AnyRenderer): Promise<EditController | null> {
  if (source.kind !== 'scene') return Promise.resolve(null);
  const folder = `/scenes/${encodeURIComponent(source.id)}/`;
  return EditController.mount({ root: viewer, canvas, scene, loader, sceneId: source.id, folder, renderer }).catch((err: unknown) => {
    console.error('editing is unavailable:', err);
    return null;
  });
}

class MissingBundle extends Error {
  constructor(
    readonly title: string,
    message: string,
  ) {
    super(message);
  }
}

async function openBundle(id: string, renderer: AnyRenderer, title: HTMLElement): Promise<Scene> {
  const base = `/scenes/${encodeURIComponent(id)}/`;
  let response: Response;
  try {
    response = await fetch(`${base}scene.json`);
  } catch (err) {
    throw new LoadError('network', `the server could not be reached (${(err as Error).message})`);
  }
  if (response.status === 404) {
    // no bundle: does the scene exist at all?
    const summary = await api.scene(id).catch((err: unknown) => {
      if (err instanceof ServerError && err.status === 404) throw new MissingBundle('There is no such scene', `No scene '${id}' is on this server; the home page lists the scenes there are.`);
      throw err;
    });
    title.textContent = summary.prompt || id;
    const why = summary.status === 'pending' ? 'it is still being made' : summary.status === 'failed' ? 'making it failed' : 'it has no 3D layers yet';
    throw new MissingBundle('This scene cannot be shown in 3D yet', `The scene exists, but ${why}. Its panorama is shown instead.`);
  }
  if (!response.ok) throw new LoadError('network', `${base}scene.json: HTTP ${response.status} ${response.statusText}`);
  const manifest = parseManifest(new Uint8Array(await response.arrayBuffer()));
  return Scene.fromManifest(manifest, base, renderer);
}

async function showPanorama(root: HTMLElement, id: string): Promise<void> {
  const summary = await api.scene(id).catch(() => null);
  if (!summary?.panorama) return;
  const side = $<HTMLElement>(root, '#viewer-error');
  side.append(Object.assign(document.createElement('img'), { id: 'panorama', src: summary.panorama, alt: summary.prompt, className: 'panorama' }));
  if (summary.prompt) $<HTMLElement>(root, '#viewer-title').textContent = summary.prompt;
}

function describe(e: SceneEntry): string {
  const range = e.depthRange ? ` · ${e.depthRange[0].toFixed(1)}–${e.depthRange[1].toFixed(1)} m` : '';
  const count = e.expectedSplats || e.splatsLoaded;
  return `${e.name}${range}${count ? ` · ${count.toLocaleString('en')} splats` : ''}`;
}

function buildToggles(root: HTMLElement, scene: Scene, renderer: AnyRenderer): void {
  for (const kind of ['layer', 'object'] as const) {
    const entries = scene.entries.filter((e) => e.kind === kind);
    const list = $<HTMLUListElement>(root, kind === 'layer' ? '#layers' : '#objects');
    $<HTMLElement>(root, kind === 'layer' ? '#layer-panel' : '#object-panel').hidden = entries.length === 0;
    list.replaceChildren(...entries.map((e) => {
      const li = document.createElement('li');
      li.dataset.id = e.id;
      li.dataset.status = e.status;
      const label = document.createElement('label');
      const box = Object.assign(document.createElement('input'), { type: 'checkbox', checked: e.visible });
      box.addEventListener('change', () => {
        scene.setVisible(e.id, box.checked);
        renderer.requestFrame();
      });
      label.append(box, ` ${describe(e)}`);
      li.append(label);
      return li;
    }));
  }
}

function fillSummary(root: HTMLElement, s: SplatData, bytes: number): void {
  factList(summaryFacts(s, bytes), $<HTMLElement>(root, '#summary-facts'));
  const summary = $<HTMLElement>(root, '#summary');
  summary.dataset.count = String(s.count);
  summary.hidden = false;
}
