/**
 * Revisions pushed by the server: `GET /api/scenes/<id>/events` (server/strata/api/scene_events.py) as an
 * EventSource. Each `revision` event carries the new scene.json, so showing it needs no further request
 * but the files that changed. The browser reconnects by itself after a dropped connection, sending the
 * last revision seen as Last-Event-ID (the server then sends the current revision only if it is newer).
 * `live` says whether pushes are arriving: while it is false the editor polls instead.
 */
import { validateManifest, type SceneManifest } from '../format/manifest';

/** The part of EventSource used here (a test passes a fake). */
export interface EventSourceLike {
  readonly readyState: number;
  onopen: ((e: Event) => void) | null;
  onerror: ((e: Event) => void) | null;
  addEventListener(type: string, listener: (e: MessageEvent) => void): void;
  close(): void;
}

/** closed: not started, stopped, or given up by the browser; deleted: the scene is gone (the stream ended) */
export type StreamState = 'connecting' | 'live' | 'closed' | 'deleted';
const CLOSED = 2; // EventSource.CLOSED

export class RevisionStream {
  state: StreamState = 'closed';
  /** revisions received by push */
  received = 0;
  onRevision: ((manifest: SceneManifest) => void) | null = null;
  onDeleted: (() => void) | null = null;
  onState: ((state: StreamState) => void) | null = null;
  private source: EventSourceLike | null = null;

  constructor(
    readonly url: string,
    private readonly open: (url: string) => EventSourceLike = (u) => new EventSource(u),
  ) {}

  /** Whether this browser can take pushes at all (else the editor only polls). */
  static supported(): boolean {
    return typeof EventSource === 'function';
  }

  start(): void {
    if (this.source) return;
    const source = this.open(this.url);
    this.source = source;
    this.set('connecting');
    source.onopen = () => this.set('live');
    // readyState CONNECTING: the browser retries (after the server's `retry:`); CLOSED: it gave up (an HTTP error)
    source.onerror = () => this.set(source.readyState === CLOSED ? 'closed' : 'connecting');
    source.addEventListener('revision', (e) => {
      let manifest: SceneManifest;
      try {
        const body = JSON.parse(String(e.data)) as { revision?: unknown; scene?: unknown };
        manifest = validateManifest(body.scene);
      } catch {
        return; // a malformed push is ignored: the next one (or a poll) brings the state
      }
      this.received++;
      this.onRevision?.(manifest);
    });
    source.addEventListener('deleted', () => {
      this.close();
      this.set('deleted');
      this.onDeleted?.();
    });
  }

  stop(): void {
    this.close();
    if (this.state !== 'deleted') this.set('closed');
  }

  private close(): void {
    this.source?.close();
    this.source = null;
  }

  private set(state: StreamState): void {
    if (state === this.state) return;
    this.state = state;
    this.onState?.(state);
  }
}
