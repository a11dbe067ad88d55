/**
 * The page's side of the WebGL2 sort worker (sort-worker.ts): one sort in flight at a time, the order it
 * returns tagged with what it was for (the views' matrices and intrinsics and the store's generation, bumped
 * on any change to the Gaussians, models or budget), callers waiting for an order fit for their views, and
 * a fresh sort for the newest views when the view moved on while one was computed.
 */
import { NEAR } from '../renderer';
import type { KeyBits } from './depth-sort';
import { sameMatrix, type GlView } from './gl-view';
import type { SortReply, SortRequest } from './sort-protocol';

/** The sort view (depth order) and the views the order must cover (the canvas, or both eyes). */
export interface SortRequestViews {
  sort: Float32Array;
  cull: GlView[];
}

export type OrderReply = Extract<SortReply, { type: 'order' }>;

/** What the renderer does around a sort. */
export interface SortHost {
  /** before each request is considered (the renderer compacts its store here) */
  prepare(): void;
  /** before a view goes to the worker (the renderer sends changed models here) */
  beforeSend(): void;
  /** an order for the request in flight arrived */
  received(reply: OrderReply): void;
  error(message: string): void;
}

interface SortState {
  id: number;
  /** the sort view and the culling views' matrices and intrinsics, flattened (what the order is for) */
  key: Float64Array;
  generation: number;
}

export function sortKey(v: SortRequestViews): Float64Array {
  const out = new Float64Array(16 + v.cull.length * 22);
  out.set(v.sort, 0);
  v.cull.forEach((c, k) => {
    out.set(c.view, 16 + k * 22);
    out.set([c.fx, c.fy, c.cx, c.cy, c.width, c.height], 32 + k * 22);
  });
  return out;
}

export class SortClient {
  /** bumped by the renderer on every change the order depends on besides the views */
  generation = 0;
  private readonly worker: Worker;
  private seq = 0;
  private inFlight: SortState | null = null;
  private sorted: SortState | null = null;
  private target: SortRequestViews | null = null;
  private waiters: { views: () => SortRequestViews; resolve: () => void }[] = [];

  constructor(
    private readonly host: SortHost,
    private readonly keyBits: KeyBits,
  ) {
    this.worker = new Worker(new URL('./sort-worker.ts', import.meta.url), { type: 'module', name: 'splat-sort' });
    this.worker.onmessage = (event: MessageEvent<SortReply>) => this.onReply(event.data);
    this.worker.onerror = (event) => host.error(`the sort worker failed: ${event.message}`);
  }

  post(message: SortRequest): void {
    const transfer = message.type === 'splats' ? [message.positions.buffer, message.scales.buffer, message.rotations.buffer, message.alphas.buffer] : [];
    this.worker.postMessage(message, transfer as Transferable[]);
  }

  /** Ask the worker to sort for `views` unless that order is there or on its way. */
  request(views: SortRequestViews): void {
    this.host.prepare();
    this.target = views;
    if (this.inFlight || this.isSorted(views)) return;
    this.host.beforeSend();
    this.inFlight = { id: ++this.seq, key: sortKey(views), generation: this.generation };
    const frusta = views.cull.map((c) => ({ view: Float32Array.from(c.view), fx: c.fx, fy: c.fy, cx: c.cx, cy: c.cy, width: c.width, height: c.height }));
    this.post({ type: 'view', id: this.inFlight.id, view: Float32Array.from(views.sort), near: NEAR, keyBits: this.keyBits, frusta });
  }

  /** true when the uploaded order was sorted for the current generation (the splats and models as they are), for whichever view */
  isCurrent(): boolean {
    return this.sorted !== null && this.sorted.generation === this.generation;
  }

  /** true when the uploaded order was sorted for `views` and the current generation */
  isSorted(views: SortRequestViews): boolean {
    return this.sorted !== null && this.sorted.generation === this.generation && sameMatrix(this.sorted.key, sortKey(views));
  }

  /** Resolves once the order for `views()` (re-read as it changes) has arrived. */
  whenSorted(views: () => SortRequestViews): Promise<void> {
    if (this.isSorted(views())) return Promise.resolve();
    this.request(views());
    return new Promise((resolve) => this.waiters.push({ views, resolve }));
  }

  /** Forget the sort in flight (it indexes a layout that no longer exists); its reply is ignored. */
  drop(): void {
    this.inFlight = null;
  }

  destroy(): void {
    this.worker.terminate();
  }

  private onReply(reply: SortReply): void {
    if (reply.type === 'error') {
      this.host.error(`the sort worker failed: ${reply.message}`);
      return;
    }
    if (!this.inFlight || reply.id !== this.inFlight.id) return;
    this.host.received(reply);
    this.sorted = this.inFlight;
    this.inFlight = null;
    for (const w of this.waiters.splice(0)) {
      if (this.isSorted(w.views())) w.resolve();
      else this.waiters.push(w);
    }
    // the view moved on while this order was computed: sort again for the newest
    const next = this.waiters[0]?.views() ?? this.target;
    if (next && !this.isSorted(next)) this.request(next);
  }
}
