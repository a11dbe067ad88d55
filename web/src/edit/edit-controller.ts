/**
 * Editing in the viewer page: press on an object to select it (also from the object list), drag to slide
 * it on its support plane, Shift / Alt + drag to turn it about the plane's normal, Ctrl+Z to undo on the
 * server, Esc to deselect. A press that misses every object is left to the camera controls (look), and
 * a click on empty space deselects. Revisions made elsewhere are pushed by the server (an event stream), or polled while it is down.
 */
import type { CameraPose } from '../camera/camera';
import type { SceneManifest, SupportPlane } from '../format/manifest';
import type { SplatData } from '../format/splats';
import { shadowId, type Scene, type SplatSource, type Transform } from '../scene/scene';
import { PlaneDrag, ROTATE_RADIANS_PER_PIXEL, rotateAbout, screenPlane, toWorld, wallPlaneFor, type Plane } from './drag';
import { HttpEditServer, takeToken } from './edit-api';
import { EditSession, type EditMessage, type RevisionSource } from './edit-session';
import { boxSegments, drawHighlight } from './highlight';
import { RevisionStream } from './revision-stream';
import { pick, pickBounds, pixelRay, type Aabb, type Pick as PickHit, type Pickable, type Ray } from './picking';
import { applySync, FileTags, manifestEntries, planSync, sameTransform } from './scene-sync';
import type { Vec3 } from './vec';
import './edit.css';

export interface EditHost {
  /** the .viewer element (holds the canvas; pointer events are taken there before the camera sees them) */
  root: HTMLElement;
  canvas: HTMLCanvasElement;
  scene: Scene;
  loader: SplatSource;
  sceneId: string;
  folder: string;
  renderer: { readonly cameraPose: CameraPose; nextFrame(): Promise<unknown>; requestFrame(): void };
}

export interface EditState {
  revision: number;
  phase: EditSession['phase'];
  pending: number;
  selected: string | null;
  dragging: boolean;
  /** drag release (or undo) -> the server's revision drawn, ms, newest last */
  roundTrips: number[];
  /** of each round trip, the wait for the server's answer (its recomposition included), ms */
  serverTimes: number[];
  /** each revision shown: ms checking the files' ETags, loading changed files, drawing the frame */
  applyTimes: { tags: number; files: number; frame: number }[];
  messages: EditMessage[];
  revisions: { revision: number; source: RevisionSource }[];
  /** how other windows' revisions arrive now: pushed (the event stream is live) or polled */
  sync: 'push' | 'poll';
  /** revisions the event stream pushed so far */
  pushed: number;
  /** objects and shadows as drawn now */
  entries: { id: string; kind: string; transform: Transform; visible: boolean; url: string }[];
}

interface Drag {
  id: string;
  /** -1: the VR controller */
  pointerId: number;
  /** where a mouse / touch press started (client pixels); null for a controller ray */
  screen: { x: number; y: number } | null;
  start: Transform;
  rotate: boolean;
  plane: PlaneDrag;
  normal: Vec3;
  pivot: Vec3;
  moved: boolean;
  current: Transform;
}

export const DRAG_THRESHOLD_PX = 3;
export const CONTROLLER_DEADBAND_M = 0.01;
export const POLL_MS = 1000;
/** after the browser gives up on the event stream (an HTTP error), try it again this much later (polling meanwhile) */
export const STREAM_RETRY_MS = 10_000;
const MESSAGE_MS = 8000;

const TOKEN_KEY = 'strata.editToken';

/** A #token= in the address goes to the tab's sessionStorage (and out of the address); the stored one otherwise. */
function editToken(): string | null {
  const { token, hash } = takeToken(location.hash);
  try {
    if (token) {
      sessionStorage.setItem(TOKEN_KEY, token);
      history.replaceState(history.state, '', `${location.pathname}${location.search}${hash}`);
    }
    return token ?? sessionStorage.getItem(TOKEN_KEY);
  } catch {
    return token; // storage refused (private mode): this page only
  }
}

export class EditController {
  readonly session: EditSession;
  selected: string | null = null;
  private readonly server: HttpEditServer;
  private readonly tags = new FileTags();
  private planes = new Map<string, SupportPlane | null>();
  private localBounds = new Map<string, Aabb>();
  private readonly splatBounds = new WeakMap<SplatData, Aabb>();
  private drag: Drag | null = null;
  private press: { x: number; y: number } | null = null;
  private readonly overlay: HTMLCanvasElement;
  private readonly message: HTMLElement;
  private readonly cleanup: (() => void)[] = [];
  private pollTimer = 0;
  private stream: RevisionStream | null = null;
  private streamRetry = 0;
  private pushWanted = true;
  private messageTimer = 0;
  private highlightKey = '';
  private rafId = 0;
  private readonly record: Pick<EditState, 'roundTrips' | 'serverTimes' | 'applyTimes' | 'messages' | 'revisions'> = { roundTrips: [], serverTimes: [], applyTimes: [], messages: [], revisions: [] };

  /** Editing for a scene the server knows (its API answers for the id); null for anything else. */
  static async mount(host: EditHost): Promise<EditController | null> {
    const manifest = host.scene.manifest;
    if (!manifest || manifest.objects.length === 0) return null;
    // the picker needs each object's Gaussians: keep them as they arrive (from now on: call this before load())
    const splats = new Map<string, SplatData>();
    const previous = host.scene.onFileLoaded;
    host.scene.onFileLoaded = (entry, s, bytes) => {
      if (entry.kind === 'object') splats.set(entry.id, s);
      previous?.(entry, s, bytes);
    };
    const ok = await fetch(`/api/scenes/${encodeURIComponent(host.sceneId)}`, { cache: 'no-store' }).then((r) => r.ok, () => false);
    if (!ok) {
      host.scene.onFileLoaded = previous;
      return null;
    }
    return new EditController(host, manifest, splats);
  }

  private constructor(
    private readonly host: EditHost,
    manifest: SceneManifest,
    private readonly splats: Map<string, SplatData>,
  ) {
    this.server = new HttpEditServer(host.sceneId, host.folder, undefined, editToken());
    this.session = new EditSession(manifest, this.server, { setTransform: (id, t) => this.showTransform(id, t), applyManifest: (m, keep) => this.applyManifest(m, keep) });
    this.session.onMessage = (m) => this.say(m);
    this.session.onRevision = (revision, source, ms, serverMs) => {
      this.record.revisions.push({ revision, source });
      if (ms !== null && serverMs !== null && (source === 'edit' || source === 'undo')) {
        this.record.roundTrips.push(ms);
        this.record.serverTimes.push(serverMs);
      }
    };
    this.learn(manifest);
    void this.tags.refresh(manifestEntries(manifest).map((e) => host.folder + e.file));

    this.overlay = Object.assign(document.createElement('canvas'), { id: 'edit-highlight', className: 'edit-highlight' });
    this.overlay.setAttribute('aria-hidden', 'true');
    this.message = Object.assign(document.createElement('div'), { id: 'edit-message', className: 'edit-message', hidden: true });
    this.message.setAttribute('role', 'status');
    host.root.append(this.overlay, this.message);
    host.root.dataset.editing = 'on';

    const on = <K extends keyof WindowEventMap>(target: HTMLElement | Window, type: K, fn: (e: WindowEventMap[K]) => void, capture = true) => {
      target.addEventListener(type, fn as EventListener, capture);
      this.cleanup.push(() => target.removeEventListener(type, fn as EventListener, capture));
    };
    on(host.root, 'pointerdown', (e) => this.down(e));
    on(host.root, 'pointermove', (e) => this.moveTo(e));
    on(host.root, 'pointerup', (e) => this.up(e));
    on(host.root, 'pointercancel', (e) => this.cancel(e));
    on(window, 'keydown', (e) => this.key(e), false);
    this.addListButtons();
    this.setPollInterval(POLL_MS);
    this.setPush(true);
    // a hidden tab gives its connection back (browsers allow 6 per server over HTTP/1.1, across tabs);
    // shown again, the new stream starts with the current revision
    const visibility = () => this.openStream(this.pushWanted && !document.hidden);
    document.addEventListener('visibilitychange', visibility);
    this.cleanup.push(() => document.removeEventListener('visibilitychange', visibility));
    const loop = () => {
      this.rafId = requestAnimationFrame(loop);
      this.redrawHighlight();
    };
    this.rafId = requestAnimationFrame(loop);
  }

  state(): EditState {
    return {
      revision: this.session.revision, phase: this.session.phase, pending: this.session.pending, selected: this.selected,
      dragging: this.drag?.moved ?? false, ...structuredClone(this.record),
      sync: this.stream?.state === 'live' ? 'push' : 'poll', pushed: this.stream?.received ?? 0,
      entries: this.host.scene.entries.filter((e) => e.kind !== 'layer').map((e) => ({ id: e.id, kind: e.kind, transform: structuredClone(e.transform), visible: e.visible, url: e.url })),
    };
  }

  /** The fallback: polls every `ms` while no push stream is live; 0 stops polling (with setPush(false), tests hold a window on an old revision). */
  setPollInterval(ms: number): void {
    clearInterval(this.pollTimer);
    this.pollTimer = ms > 0 ? window.setInterval(() => {
      // a missed poll is retried on the next tick
      if (!document.hidden && this.stream?.state !== 'live') void this.session.poll().catch(() => undefined);
    }, ms) : 0;
  }

  /** Other windows' revisions pushed by the server (GET /api/scenes/<id>/events); false closes the stream. */
  setPush(on: boolean): void {
    this.pushWanted = on;
    this.openStream(on && !document.hidden);
  }

  private openStream(on: boolean): void {
    if (on && this.stream) return;
    clearTimeout(this.streamRetry);
    const old = this.stream;
    this.stream = null;
    old?.stop();
    if (!on || !RevisionStream.supported()) return;
    const stream = new RevisionStream(`/api/scenes/${encodeURIComponent(this.host.sceneId)}/events`);
    stream.onRevision = (m) => void this.session.pushed(m).catch(() => undefined);
    stream.onState = (state) => {
      if (state === 'closed' && this.stream === stream) {
        this.stream = null; // polled meanwhile
        this.streamRetry = window.setTimeout(() => this.openStream(this.pushWanted && !document.hidden), STREAM_RETRY_MS);
      }
    };
    stream.onDeleted = () => this.say({ kind: 'failed', text: 'This scene was deleted on the server; what is shown can no longer be edited.' });
    this.stream = stream;
    stream.start();
  }

  select(id: string | null): void {
    if (id !== null) this.host.scene.find(id);
    this.selected = id;
    this.host.root.dataset.selected = id ?? '';
    for (const li of this.host.root.querySelectorAll<HTMLElement>('#objects li[data-id]')) li.toggleAttribute('data-selected', li.dataset.id === id);
    this.highlightKey = '';
  }

  destroy(): void {
    clearInterval(this.pollTimer);
    this.setPush(false);
    clearTimeout(this.streamRetry);
    clearTimeout(this.messageTimer);
    cancelAnimationFrame(this.rafId);
    for (const c of this.cleanup.splice(0)) c();
    this.overlay.remove();
    this.message.remove();
  }

  // --- pointer input ------------------------------------------------------------------------------

  private devicePoint(e: PointerEvent): [number, number] {
    const r = this.host.canvas.getBoundingClientRect();
    return [((e.clientX - r.left) * this.host.canvas.width) / r.width, ((e.clientY - r.top) * this.host.canvas.height) / r.height];
  }

  private pickables(): Pickable[] {
    return this.host.scene.entries.filter((e) => e.kind === 'object').map((e) => ({
      id: e.id, transform: e.transform, visible: e.visible, splats: this.splats.get(e.id) ?? null, bounds: this.boundsOf(e.id),
    }));
  }

  private boundsOf(id: string): Aabb {
    const s = this.splats.get(id);
    if (!s) return this.localBounds.get(id) ?? { min: [0, 0, 0], max: [0, 0, 0] };
    let b = this.splatBounds.get(s);
    if (!b) this.splatBounds.set(s, (b = pickBounds(s)));
    return b;
  }

  /** Start moving the picked object: on its support plane, the wall behind it, or across the view. */
  private grab(hit: PickHit, ray: Ray, pointerId: number, screen: { x: number; y: number } | null, rotate: boolean): void {
    this.select(hit.id);
    const entry = this.host.scene.find(hit.id);
    const support = this.planes.get(hit.id) ?? null;
    const b = this.boundsOf(hit.id);
    const pivot = toWorld(entry.transform, [(b.min[0] + b.max[0]) / 2, (b.min[1] + b.max[1]) / 2, (b.min[2] + b.max[2]) / 2]);
    const wall = support ? null : wallPlaneFor(pivot, this.host.scene.manifest?.planes ?? []);
    const plane: Plane = support ? { normal: support.normal, offset: support.offset } : wall ?? screenPlane(ray.dir, hit.point);
    this.drag = {
      id: hit.id, pointerId, screen, start: entry.transform, rotate, plane: new PlaneDrag(entry.transform, hit.point, plane),
      normal: support || wall ? plane.normal : [0, 1, 0], pivot, moved: false, current: entry.transform,
    };
  }

  /** The drag's next ray (and, for a mouse, the cursor: a rotation follows its horizontal travel). */
  private dragTo(ray: Ray, screen: { x: number; y: number } | null): void {
    const d = this.drag!;
    const next = d.rotate && d.screen && screen
      ? rotateAbout(d.start, d.normal, d.pivot, -(screen.x - d.screen.x) * ROTATE_RADIANS_PER_PIXEL)
      : d.plane.move(ray);
    if (!next) return; // the ray left the plane (towards the horizon): stay at the last good place
    // a controller is never quite still: under CONTROLLER_DEADBAND of travel a trigger press only selects
    if (!d.moved && !d.screen && Math.hypot(...next.translation.map((v, i) => v - d.start.translation[i])) < CONTROLLER_DEADBAND_M) return;
    d.moved = true;
    d.current = next;
    this.session.preview(d.id, next);
  }

  /** Commit the drag (a press that never moved only selected). */
  private release(): void {
    const d = this.drag;
    this.drag = null;
    if (d?.moved) void this.session.move(d.id, d.current);
  }

  /** For the VR controller ray (xr/xr-walkthrough.ts XrSelectionListener): trigger on an object drags it like the mouse. */
  rayListener(): { onSelect(id: string | null, ray: Ray, hit: PickHit | null): void; onDrag(id: string, ray: Ray): void; onRelease(id: string, ray: Ray): void } {
    return {
      onSelect: (id, ray, hit) => {
        if (this.drag) return;
        if (id && hit) this.grab(hit, ray, -1, null, false);
        else this.select(null);
      },
      onDrag: (id, ray) => {
        if (this.drag?.id === id && this.drag.pointerId === -1) this.dragTo(ray, null);
      },
      onRelease: (id) => {
        if (this.drag?.id === id && this.drag.pointerId === -1) this.release();
      },
    };
  }

  private cursorRay(e: PointerEvent): Ray {
    const [x, y] = this.devicePoint(e);
    return pixelRay(this.host.renderer.cameraPose, x, y, this.host.canvas.width, this.host.canvas.height);
  }

  private down(e: PointerEvent): void {
    if (e.button !== 0 || this.drag || e.target !== this.host.canvas) return;
    const ray = this.cursorRay(e);
    const hit = pick(ray, this.pickables());
    if (!hit) {
      this.press = { x: e.clientX, y: e.clientY };
      return; // the camera's
    }
    e.stopPropagation();
    e.preventDefault();
    this.grab(hit, ray, e.pointerId, { x: e.clientX, y: e.clientY }, e.shiftKey || e.altKey);
    this.host.canvas.setPointerCapture?.(e.pointerId);
  }

  private moveTo(e: PointerEvent): void {
    const d = this.drag;
    if (!d || e.pointerId !== d.pointerId) return;
    e.stopPropagation();
    if (!d.moved && d.screen && Math.hypot(e.clientX - d.screen.x, e.clientY - d.screen.y) < DRAG_THRESHOLD_PX) return;
    this.dragTo(this.cursorRay(e), { x: e.clientX, y: e.clientY });
  }

  private up(e: PointerEvent): void {
    const d = this.drag;
    if (!d || e.pointerId !== d.pointerId) {
      if (this.press && Math.hypot(e.clientX - this.press.x, e.clientY - this.press.y) < DRAG_THRESHOLD_PX && e.target === this.host.canvas) this.select(null);
      this.press = null;
      return;
    }
    e.stopPropagation();
    this.release();
  }

  private cancel(e: PointerEvent): void {
    const d = this.drag;
    if (!d || e.pointerId !== d.pointerId) return;
    this.drag = null;
    if (d.moved) this.session.preview(d.id, d.start);
  }

  private key(e: KeyboardEvent): void {
    if (e.target instanceof HTMLInputElement || e.target instanceof HTMLTextAreaElement || e.target instanceof HTMLSelectElement) return;
    if ((e.ctrlKey || e.metaKey) && !e.shiftKey && e.code === 'KeyZ') {
      e.preventDefault();
      void this.session.undo();
    } else if (e.code === 'Escape' && this.selected) {
      this.select(null);
    }
  }

  // --- the scene ----------------------------------------------------------------------------------

  /** An optimistic (or reverted) transform; the object's contact shadow hides until the server has one for where it stands. */
  private showTransform(id: string, t: Transform): void {
    const scene = this.host.scene;
    scene.setTransform(id, t);
    const shadow = scene.entries.find((e) => e.id === shadowId(id));
    const confirmed = this.session?.confirmedTransform(id);
    const atServer = confirmed !== undefined && sameTransform(confirmed, t);
    if (shadow && shadow.visible !== (atServer && scene.find(id).visible)) scene.setVisible(shadow.id, atServer && scene.find(id).visible, false);
    this.host.renderer.requestFrame();
  }

  private async applyManifest(m: SceneManifest, keep: ReadonlySet<string>): Promise<void> {
    const t0 = performance.now();
    const urls = manifestEntries(m).map((e) => this.host.folder + e.file);
    const changed = await this.tags.refresh(urls);
    const t1 = performance.now();
    const failures = await applySync(this.host.scene, this.host.loader, planSync(this.host.scene.entries, m, this.host.folder, changed, keep), keep);
    this.host.scene.manifest = m;
    this.learn(m);
    this.addListButtons();
    for (const box of this.host.root.querySelectorAll<HTMLInputElement>('#layers li[data-id] input, #objects li[data-id] input')) {
      const e = this.host.scene.entries.find((x) => x.id === box.closest<HTMLElement>('li')!.dataset.id);
      if (e) box.checked = e.visible;
    }
    if (failures.length) this.say({ kind: 'failed', text: `Revision ${m.revision} is shown, but some files could not be loaded: ${failures.join('; ')}` });
    this.highlightKey = '';
    const t2 = performance.now();
    await this.host.renderer.nextFrame();
    this.record.applyTimes.push({ tags: t1 - t0, files: t2 - t1, frame: performance.now() - t2 });
  }

  private learn(m: SceneManifest): void {
    this.planes = new Map(m.objects.map((o) => [o.id, o.support_plane]));
    this.localBounds = new Map(m.objects.map((o) => [o.id, { min: [...o.local_aabb.min], max: [...o.local_aabb.max] } as Aabb]));
  }

  // --- the page -----------------------------------------------------------------------------------

  private addListButtons(): void {
    for (const li of this.host.root.querySelectorAll<HTMLElement>('#objects li[data-id]')) {
      if (li.querySelector('button.select')) continue;
      const id = li.dataset.id!;
      const button = Object.assign(document.createElement('button'), { type: 'button', className: 'select', textContent: 'select' });
      button.setAttribute('aria-label', `select ${id}`);
      button.addEventListener('click', () => this.select(this.selected === id ? null : id));
      li.append(button);
    }
  }

  private say(m: EditMessage): void {
    this.record.messages.push(m);
    this.message.textContent = m.text;
    this.message.dataset.kind = m.kind;
    this.message.hidden = false;
    clearTimeout(this.messageTimer);
    this.messageTimer = window.setTimeout(() => (this.message.hidden = true), MESSAGE_MS);
  }

  private redrawHighlight(): void {
    const { canvas } = this.host;
    const id = this.selected;
    const pose = this.host.renderer.cameraPose;
    const entry = id ? this.host.scene.entries.find((e) => e.id === id) : undefined;
    const pendingState = this.session.pending > 0 ? 'pending' : 'selected';
    const key = entry ? JSON.stringify([pose, entry.transform, entry.visible, canvas.width, canvas.height, pendingState, this.splats.has(entry.id)]) : 'none';
    if (key === this.highlightKey) return;
    this.highlightKey = key;
    if (this.overlay.width !== canvas.width || this.overlay.height !== canvas.height) {
      this.overlay.width = canvas.width;
      this.overlay.height = canvas.height;
    }
    const ctx = this.overlay.getContext('2d');
    if (!ctx) return;
    drawHighlight(ctx, entry && entry.visible ? boxSegments(pose, entry.transform, this.boundsOf(entry.id), canvas.width, canvas.height) : [], pendingState);
  }
}
