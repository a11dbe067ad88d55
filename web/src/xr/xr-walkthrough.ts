/**
 * The WebXR walkthrough: an immersive-vr session drawn by the WebGL2 renderer into an XRWebGLLayer.
 * Per XR frame: the headset's views (each eye's XR projection and view matrix, placed in the scene by
 * the rig, xr-math.ts), one depth sort for the viewer pose (the centre between the eyes) shared by both
 * eyes, thumbstick locomotion (locomotion.ts), and a controller ray that selects objects.
 *
 * Selection interface (for the editing module, web/src/edit/): set `listener`:
 *   onSelect(objectId | null, ray, hit)  trigger pressed; the object the ray hits first (null: none).
 *                                        The hit is the ray against each object's world AABB, refined
 *                                        against its Gaussians (edit/picking.ts pick()).
 *   onDrag(objectId, ray)                every XR frame while the trigger stays down on that object: the
 *                                        controller's current world ray (e.g. PlaneDrag.move(ray)).
 *   onRelease(objectId, ray)             trigger released (commit the edit here).
 * Rays are in world metres with a unit direction, the same Ray type the mouse picking uses.
 *
 * XRGPUBinding (WebXR layers over WebGPU) is not implemented: the WebGPU renderer's camera is symmetric
 * (one focal length, centred principal point) with no per-eye viewport, and no browser here exposes the
 * binding to test against; a VR-capable browser gets the WebGL2 path (choose-renderer.ts).
 */
import { vec3 } from 'gl-matrix';
import type { CameraPose } from '../camera/camera';
import type { Pick, Ray } from '../edit/picking';
import { viewFromProjection, type GlView } from '../render/webgl2/gl-view';
import type { WebGl2Renderer } from '../render/webgl2/webgl2-renderer';
import { Locomotion, thumbstick } from './locomotion';
import { alignRig, headingOf, invertRigid, multiply, poseOfHead, rigMatrix, transformDirection, transformPoint, type Rig, type Vec3 } from './xr-math';

export interface XrSelectionListener {
  onSelect?(objectId: string | null, ray: Ray, hit: Pick | null): void;
  onDrag?(objectId: string, ray: Ray): void;
  onRelease?(objectId: string, ray: Ray): void;
}

export interface EyeReadback {
  eye: XREye;
  /** the eye's viewport in the layer's framebuffer (bottom-left origin) */
  viewport: { x: number; y: number; width: number; height: number };
  /** RGBA, top row first */
  rgba: Uint8Array;
  /** the eye's world -> eye matrix and projection, as drawn */
  view: number[];
  projection: number[];
}

export interface XrFrameInfo {
  frames: number;
  rig: Rig;
  /** the head's world pose as a viewer camera */
  head: CameraPose | null;
  views: number;
  /** instances drawn in the last frame */
  splatsDrawn: number;
  /** true when the last frame's order was sorted for that frame's centre view */
  sortedForFrame: boolean;
  /** the object the last trigger press selected (null: it hit nothing) */
  selected: string | null;
  /** the trigger is held on `selected` */
  dragging: boolean;
}

export class XrWalkthrough {
  listener: XrSelectionListener = {};
  onEnd: ((lastHead: CameraPose | null) => void) | null = null;
  readonly locomotion = new Locomotion();
  private rig: Rig | null = null;
  private refSpace: XRReferenceSpace | null = null;
  private layer: XRWebGLLayer | null = null;
  private lastTime = 0;
  private frames = 0;
  private headWorld: Float32Array | null = null;
  private lastViews = 0;
  private sortedForFrame = false;
  private selection: { id: string; source: XRInputSource } | null = null;
  private lastSelected: string | null = null;
  private readbacks: ((eyes: EyeReadback[]) => void)[] = [];
  private ended = false;

  private constructor(
    readonly session: XRSession,
    private readonly renderer: WebGl2Renderer,
    private readonly startPose: CameraPose,
    private readonly pick: (ray: Ray) => Pick | null,
  ) {}

  static async start(renderer: WebGl2Renderer, startPose: CameraPose, pick: (ray: Ray) => Pick | null): Promise<XrWalkthrough> {
    const xr = navigator.xr;
    if (!xr) throw new Error('this browser has no WebXR');
    const session = await xr.requestSession('immersive-vr', { optionalFeatures: ['local-floor'] });
    const walk = new XrWalkthrough(session, renderer, startPose, pick);
    try {
      await walk.begin();
    } catch (err) {
      await session.end().catch(() => undefined);
      throw err;
    }
    return walk;
  }

  get info(): XrFrameInfo {
    return {
      frames: this.frames, rig: this.rig ? { position: [...this.rig.position], yaw: this.rig.yaw } : { position: [0, 0, 0], yaw: 0 },
      head: this.headWorld ? poseOfHead(this.headWorld, this.startPose.fovY) : null, views: this.lastViews,
      splatsDrawn: this.renderer.stats.splatsDrawn, sortedForFrame: this.sortedForFrame, selected: this.lastSelected, dragging: this.selection !== null,
    };
  }

  /** Read every eye's viewport back from the layer's framebuffer on the next frame drawn with a fresh sort. */
  readEyes(): Promise<EyeReadback[]> {
    return new Promise((resolve) => this.readbacks.push(resolve));
  }

  end(): Promise<void> {
    return this.session.end();
  }

  private async begin(): Promise<void> {
    const gl = this.renderer.gl;
    await gl.makeXRCompatible();
    this.layer = new XRWebGLLayer(this.session, gl, { antialias: false, depth: false, stencil: false, alpha: false, framebufferScaleFactor: 1 });
    await this.session.updateRenderState({ baseLayer: this.layer, depthNear: 0.05, depthFar: 1000 });
    this.refSpace = await this.session.requestReferenceSpace('local-floor').catch(() => this.session.requestReferenceSpace('local'));
    this.renderer.windowLoop = false;
    this.session.addEventListener('selectstart', (e) => this.selectStart(e as XRInputSourceEvent));
    this.session.addEventListener('selectend', (e) => this.selectEnd(e as XRInputSourceEvent));
    this.session.addEventListener('end', () => this.finish());
    this.session.requestAnimationFrame((t, f) => this.frame(t, f));
  }

  private finish(): void {
    if (this.ended) return;
    this.ended = true;
    this.renderer.windowLoop = true;
    const head = this.headWorld ? poseOfHead(this.headWorld, this.startPose.fovY) : null;
    if (head) this.renderer.setPose(head);
    this.renderer.requestFrame();
    this.onEnd?.(head);
  }

  private frame(time: number, frame: XRFrame): void {
    if (this.ended) return;
    this.session.requestAnimationFrame((t, f) => this.frame(t, f));
    const pose = frame.getViewerPose(this.refSpace!);
    if (!pose) return;
    const dt = this.lastTime ? Math.min(0.1, (time - this.lastTime) / 1000) : 0;
    this.lastTime = time;
    const headTracking = pose.transform.matrix;
    this.rig ??= alignRig(this.startPose, headTracking);
    this.rig = this.move(this.rig, headTracking, dt);
    const rig = this.rig;
    const trackingFromWorld = invertRigid(rigMatrix(rig));
    this.headWorld = multiply(rigMatrix(rig), headTracking);

    const layer = this.layer!;
    const views: GlView[] = pose.views.map((v) => viewFromProjection(multiply(v.transform.inverse.matrix, trackingFromWorld), v.projectionMatrix, layer.getViewport(v)!));
    // one sort for the centre between the eyes (the viewer pose), shared by both
    const sortViews = { sort: multiply(pose.transform.inverse.matrix, trackingFromWorld), cull: views };
    this.renderer.sortFor(sortViews);
    this.sortedForFrame = this.renderer.isSorted(sortViews);
    this.renderer.drawViews(views, layer.framebuffer, layer.framebufferWidth, layer.framebufferHeight);
    this.frames++;
    this.lastViews = views.length;

    if (this.selection) {
      const ray = this.rayOf(frame, this.selection.source, rig);
      if (ray) this.listener.onDrag?.(this.selection.id, ray);
    }
    if (this.readbacks.length && this.sortedForFrame) {
      const gl = this.renderer.gl;
      gl.bindFramebuffer(gl.FRAMEBUFFER, layer.framebuffer);
      const eyes = pose.views.map((v, i) => {
        const vp = views[i];
        const { rgba } = this.renderer.readFramebuffer(vp.x, vp.y, vp.width, vp.height);
        return { eye: v.eye, viewport: { x: vp.x, y: vp.y, width: vp.width, height: vp.height }, rgba, view: Array.from(vp.view), projection: Array.from(v.projectionMatrix) };
      });
      for (const r of this.readbacks.splice(0)) r(eyes);
    }
  }

  /** Locomotion from the controllers' thumbsticks: left moves, right snap-turns. */
  private move(rig: Rig, headTracking: Float32Array, dt: number): Rig {
    let move: [number, number] = [0, 0];
    let turn = 0;
    for (const source of this.session.inputSources) {
      const [x, y] = thumbstick(source.gamepad);
      if (source.handedness === 'left') move = [x, y];
      else if (source.handedness === 'right') turn = x;
    }
    const headWorld = multiply(rigMatrix(rig), headTracking);
    return this.locomotion.step(rig, { move, turn }, headingOf(headWorld), [headWorld[12], headWorld[13], headWorld[14]], dt);
  }

  private rayOf(frame: XRFrame, source: XRInputSource, rig: Rig): Ray | null {
    const pose = frame.getPose(source.targetRaySpace, this.refSpace!);
    if (!pose) return null;
    const world = multiply(rigMatrix(rig), pose.transform.matrix);
    const dir = transformDirection(world, [0, 0, -1]);
    return { origin: transformPoint(world, [0, 0, 0]), dir: vec3.normalize(dir, dir) as Vec3 };
  }

  private selectStart(event: XRInputSourceEvent): void {
    if (!this.rig) return;
    const ray = this.rayOf(event.frame, event.inputSource, this.rig);
    if (!ray) return;
    const hit = this.pick(ray);
    this.selection = hit ? { id: hit.id, source: event.inputSource } : null;
    this.lastSelected = hit?.id ?? null;
    this.listener.onSelect?.(hit?.id ?? null, ray, hit);
  }

  private selectEnd(event: XRInputSourceEvent): void {
    const s = this.selection;
    if (!s || s.source !== event.inputSource || !this.rig) return;
    this.selection = null;
    const ray = this.rayOf(event.frame, event.inputSource, this.rig);
    if (ray) this.listener.onRelease?.(s.id, ray);
  }
}
