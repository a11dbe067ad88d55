/**
 * The 3D viewer page: a full-window canvas, a progress bar (bytes and splats), the layer and object
 * panel, a stats overlay, and an error panel in plain words. Opens a bundle (/scenes/<id>) or one
 * loose file (?url=…). `#cam=…` sets the start view and follows the camera; `ui=0` hides every overlay.
 * Exposes window.strata.viewer for the browser tests.
 */
import { focalPixels } from '../camera/camera';
import { FlyControls } from '../camera/fly-controls';
import { walkableGrid } from '../camera/walk';
import { framingPose } from '../camera/framing';
import { FragmentWriter, readViewFragment } from '../camera/view-fragment';
import type { SplatLoader } from '../format/splat-loader';
import { createRenderer, requestedRenderer, type ChosenRenderer, type Renderer } from '../render/choose-renderer';
import { mountXr } from '../xr/xr-page';
import { deviceClass, splatBudget } from '../scene/lod-select';
import { LodStreamer } from '../scene/lod-stream';
import { Scene } from '../scene/scene';
import { EditController } from '../edit/edit-controller';
import { explain } from './explain';
import { MissingBundle, openBundle, showPanorama } from './open-bundle';
import { viewerHandle, type ViewerHandle } from './viewer-handle';
import { buildToggles, fillSummary, showProgress, showRendererPath, startStats } from './viewer-panel';

export type { ProjectedGaussian, ViewerHandle } from './viewer-handle';
export type ViewerSource = { kind: 'scene'; id: string } | { kind: 'url'; url: string };

const $ = <T extends HTMLElement>(root: ParentNode, sel: string) => root.querySelector(sel) as T;

const PAGE = (showUi: boolean) => `
    <div class="viewer" data-state="starting">
      <canvas id="view" tabindex="0" aria-label="3D view: drag to look, WASD to move, Q / E down / up, wheel for speed"></canvas>
      <div class="overlay" ${showUi ? '' : 'hidden'}>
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

/** The error panel: `show` tells what went wrong; `fail` also hides everything there is no point in showing. */
function errorPanel(root: HTMLElement) {
  const viewer = $<HTMLElement>(root, '.viewer');
  const box = $<HTMLElement>(root, '#viewer-error');
  const show = (heading: string, detail: string, kind: string) => {
    box.replaceChildren(Object.assign(document.createElement('h2'), { textContent: heading }), Object.assign(document.createElement('p'), { textContent: detail }));
    box.dataset.kind = kind;
    box.hidden = false;
    viewer.dataset.state = 'error';
  };
  const fail = (err: unknown) => {
    const e = err instanceof MissingBundle ? { title: err.title, detail: err.message, kind: 'network' } : explain(err);
    show(e.title, e.detail, e.kind);
    for (const sel of ['#load', '#stats', '#reset-view', '#walk-mode', '.hint']) $<HTMLElement>(root, sel).hidden = true;
  };
  return { box, show, fail };
}

/** The renderer for this page (`?renderer=`, `?budget=` or the device class's budget), or null after saying why not. */
async function startRenderer(root: HTMLElement, canvas: HTMLCanvasElement, errors: ReturnType<typeof errorPanel>): Promise<{ chosen: ChosenRenderer; budget: number } | null> {
  try {
    const budget = splatBudget(location.search, await deviceClass());
    const chosen = await createRenderer(canvas, requestedRenderer(location.search), { budget });
    const renderer = chosen.renderer;
    renderer.onError = (message) => errors.show('The 3D renderer failed', `${message.split('\n')[0]}. This is a bug in Strata or the GPU ran out of memory; reload to try again.`, 'internal');
    void renderer.lost.then((message) => errors.show(renderer.kind === 'webgpu' ? 'The graphics device was lost' : 'The graphics context was lost', `${message}. Reload the page to start again.`, renderer.kind));
    showRendererPath(root, chosen);
    return { chosen, budget };
  } catch (err) {
    errors.fail(err);
    return null;
  }
}

/** Fly / walk controls, the #cam= fragment and the reset button; returns the controls and a setter for the reset view. */
function startControls(root: HTMLElement, canvas: HTMLCanvasElement, renderer: Renderer, scene: Scene, fragment: ReturnType<typeof readViewFragment>) {
  const view = { home: scene.capturePose, moved: fragment.pose !== null };
  renderer.setPose(fragment.pose ?? view.home);
  const writer = new FragmentWriter();
  const controls = new FlyControls(canvas, () => renderer.cameraPose, (pose) => {
    view.moved = true;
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
      view.moved = true;
      renderer.setPose(next.pose);
    }
    $<HTMLElement>(root, '.overlay').hidden = !next.showUi;
  };
  window.addEventListener('hashchange', onHash);
  $<HTMLButtonElement>(root, '#reset-view').onclick = () => {
    renderer.setPose(view.home);
    writer.write(view.home);
  };
  const destroy = () => {
    window.removeEventListener('hashchange', onHash);
    writer.flush();
    controls.destroy();
  };
  return { controls, view, destroy };
}

/** Load every file (coarsest levels first, then what the view needs); the page says what failed, if anything. */
function loadScene(root: HTMLElement, scene: Scene, loader: SplatLoader, lod: LodStreamer, errors: ReturnType<typeof errorPanel>): Promise<void> {
  const viewer = $<HTMLElement>(root, '.viewer');
  viewer.dataset.state = 'loading';
  return scene.load(loader).then(() => lod.settled()).then(() => {
    showProgress(root, scene);
    const failed = scene.failures;
    if (failed.length > 0) {
      const first = explain(failed[0].error);
      const names = failed.map((e) => `${e.kind} '${e.name}'`).join(', ');
      errors.show(
        failed.length === scene.entries.length ? first.title : `${failed.length} of ${scene.entries.length} files could not be loaded`,
        failed.length === scene.entries.length ? `${names}: ${first.detail}` : `${names}: ${first.title.toLowerCase()}. ${first.detail}`,
        first.kind,
      );
    } else {
      viewer.dataset.state = 'ready';
      $<HTMLElement>(root, '#load').hidden = true;
    }
  });
}

export async function mountViewer(root: HTMLElement, source: ViewerSource, loader: SplatLoader): Promise<ViewerHandle | null> {
  const fragment = readViewFragment(location.hash);
  document.body.classList.add('viewing');
  root.innerHTML = PAGE(fragment.showUi);
  const viewer = $<HTMLElement>(root, '.viewer');
  const canvas = $<HTMLCanvasElement>(root, '#view');
  const title = $<HTMLElement>(root, '#viewer-title');
  const errors = errorPanel(root);
  title.textContent = source.kind === 'url' ? decodeURIComponent(source.url.split('/').pop() || source.url) : source.id;

  const started = await startRenderer(root, canvas, errors);
  if (!started) {
    if (source.kind === 'scene') void showPanorama(root, source.id);
    return null;
  }
  const renderer = started.chosen.renderer;
  let scene: Scene;
  try {
    scene = source.kind === 'scene' ? await openBundle(source.id, renderer, title) : Scene.fromFile(source.url, renderer);
  } catch (err) {
    errors.fail(err);
    renderer.destroy();
    if (source.kind === 'scene' && err instanceof MissingBundle) void showPanorama(root, source.id);
    return null;
  }
  if (source.kind === 'scene') title.textContent = scene.title;
  renderer.reserve(scene.progress.splatsExpected, 0); // one allocation instead of a copy per arriving file

  const { controls, view, destroy: stopControls } = startControls(root, canvas, renderer, scene, fragment);
  buildToggles(root, scene, renderer);
  scene.onChange = () => showProgress(root, scene);
  if (source.kind === 'url') {
    scene.onFileLoaded = (_e, splats, bytes) => {
      fillSummary(root, splats, bytes);
      view.home = framingPose(splats.positions, splats.count);
      if (!view.moved) renderer.setPose(view.home);
    };
  }
  // VR before editing: both chain scene.onFileLoaded, and the editor restores its predecessor when it turns itself off
  const xr = mountXr({ panel: $<HTMLElement>(root, 'aside.panel.side'), renderer, scene, pose: () => renderer.cameraPose });
  const editing = startEditing(source, viewer, canvas, scene, loader, renderer);
  void editing.then((e) => e && (xr.listener = e.rayListener())); // the VR controller ray drags objects as the mouse does
  // levels of detail follow the head in VR, the desktop camera otherwise
  const lod = new LodStreamer(scene, loader, started.budget, () => {
    const pose = xr.info()?.head ?? renderer.cameraPose;
    return { position: pose.position, focal: focalPixels(pose.fovY, canvas.height) };
  }, renderer);
  // bytes until the first frame: those fetched when a frame first draws with Gaussians in the store
  let firstFrameBytes: number | null = null;
  renderer.onBeforeDraw = (now) => {
    lod.step(now);
    if (firstFrameBytes === null && renderer.stats.splatsLoaded > 0) firstFrameBytes = scene.progress.bytesLoaded;
  };
  const loaded = loadScene(root, scene, loader, lod, errors);

  const stopStats = startStats(root, renderer, lod);
  window.addEventListener('pagehide', () => {
    stopStats();
    stopControls();
    void editing.then((e) => e?.destroy());
    renderer.destroy();
  }, { once: true });

  const setVisible = (id: string, visible: boolean) => {
    scene.setVisible(id, visible);
    const box = root.querySelector<HTMLInputElement>(`li[data-id="${CSS.escape(id)}"] input`);
    if (box) box.checked = visible;
  };
  return viewerHandle({ viewer, errorBox: errors.box, renderer, scene, lod, controls, firstFrameBytes: () => firstFrameBytes, setVisible, loaded, xr, editing });
}

/** Editing (web/src/edit/): scenes the server can edit, set up before the files load so picking gets their splats. */
function startEditing(source: ViewerSource, viewer: HTMLElement, canvas: HTMLCanvasElement, scene: Scene, loader: SplatLoader, renderer: Renderer): Promise<EditController | null> {
  if (source.kind !== 'scene') return Promise.resolve(null);
  const folder = `/scenes/${encodeURIComponent(source.id)}/`;
  return EditController.mount({ root: viewer, canvas, scene, loader, sceneId: source.id, folder, renderer }).catch((err: unknown) => {
    console.error('editing is unavailable:', err);
    return null;
  });
}
