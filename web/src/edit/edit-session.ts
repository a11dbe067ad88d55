/**
 * Editing against the server with optimistic updates. A move shows at once (the caller moves the object),
 * then goes to the server with the revision it was made on; edits go one at a time, each on the newest
 * revision. The server's answer (its recomposed scene.json: snapped transforms, new files) replaces the
 * optimistic state. A 409 means someone else edited first: the current revision is loaded and the user
 * told. Any other failure puts the object back where the server has it, with the server's message.
 * Undo asks the server to undo its newest edit (itself a new revision). Pure logic: the server and the
 * scene are interfaces, so the state machine is tested without a browser.
 */
import type { SceneManifest } from '../format/manifest';
import type { Transform } from '../scene/scene';

export interface EditResponse {
  revision: number;
  scene: SceneManifest;
  /** why the server placed a moved object elsewhere than asked (off the floor's edge, inside a wall), if it did */
  clamped?: string | null;
}

/** The server's answer to an edit on a stale base revision (HTTP 409 stale_revision). */
export class EditConflict extends Error {
  override readonly name = 'EditConflict';
  constructor(readonly revision: number, message: string) {
    super(message);
  }
}

/** The server refused or failed the edit (any other 4xx / 5xx, or no answer). */
export class EditFailed extends Error {
  override readonly name = 'EditFailed';
  constructor(message: string, readonly status: number | null, readonly code: string | null) {
    super(message);
  }
}

export interface EditServer {
  moveObject(id: string, baseRevision: number, transform: Transform): Promise<EditResponse>;
  undo(baseRevision: number): Promise<EditResponse>;
  /** the revision the server holds now (cheap: polled while no push stream is live) */
  revision(): Promise<number>;
  /** the current scene.json */
  manifest(): Promise<SceneManifest>;
}

export interface EditTarget {
  setTransform(id: string, transform: Transform): void;
  /** Show revision `manifest`; objects in `keep` keep their optimistic transform (an edit of theirs is still queued). */
  applyManifest(manifest: SceneManifest, keep: ReadonlySet<string>): Promise<void>;
}

export type EditMessageKind = 'conflict' | 'failed' | 'undone' | 'remote' | 'clamped';
export interface EditMessage {
  kind: EditMessageKind;
  text: string;
}

export type RevisionSource = 'edit' | 'undo' | 'remote' | 'conflict';

type Op = { kind: 'move'; id: string; transform: Transform; sentAt: number } | { kind: 'undo'; sentAt: number };

export class EditSession {
  /** the revision shown (the last one adopted from the server) */
  revision: number;
  /** 'idle' | 'sending' (an edit or undo in flight) | 'reloading' */
  phase: 'idle' | 'sending' | 'reloading' = 'idle';
  onMessage: ((m: EditMessage) => void) | null = null;
  /**
   * A revision was adopted and drawn by `target`. `ms`: from the op's start (the drag release, or the undo key)
   * to drawn; `serverMs`: the part spent waiting for the server's answer (both null for a remote revision).
   */
  onRevision: ((revision: number, source: RevisionSource, ms: number | null, serverMs: number | null) => void) | null = null;
  private confirmed = new Map<string, Transform>();
  private readonly queue: Op[] = [];
  private pumping: Promise<void> | null = null;
  /** a pushed revision that came while an edit was in flight: shown once the queue drains, if still newer */
  private deferred: SceneManifest | null = null;

  constructor(
    manifest: SceneManifest,
    private readonly server: EditServer,
    private readonly target: EditTarget,
    private readonly now: () => number = () => performance.now(),
  ) {
    this.revision = manifest.revision;
    this.remember(manifest);
  }

  /** The transform the server has for an object (as of `revision`). */
  confirmedTransform(id: string): Transform | undefined {
    return this.confirmed.get(id);
  }

  /** edits queued or in flight, and a reload under way: 0 when what is shown is settled */
  get pending(): number {
    return this.queue.length + (this.phase === 'idle' ? 0 : 1);
  }

  /** An in-progress drag: only drawn. */
  preview(id: string, transform: Transform): void {
    this.target.setTransform(id, transform);
  }

  /** A finished drag: drawn now, sent when the edits before it are answered. Resolves once it is settled. */
  move(id: string, transform: Transform): Promise<void> {
    this.target.setTransform(id, transform);
    this.queue.push({ kind: 'move', id, transform, sentAt: this.now() });
    return this.pump();
  }

  undo(): Promise<void> {
    this.queue.push({ kind: 'undo', sentAt: this.now() });
    return this.pump();
  }

  /** Load the server's revision if it moved on and nothing of ours is queued; true when it did. */
  async poll(): Promise<boolean> {
    if (this.phase !== 'idle' || this.queue.length > 0) return false;
    const latest = await this.server.revision();
    // 0: the scene was never edited, so the server's revision is the bundle's own
    if (latest <= this.revision || this.phase !== 'idle' || this.queue.length > 0) return false;
    await this.reload('remote', null);
    return true;
  }

  /**
   * A revision the server pushed (its whole scene.json): shown at once when nothing of ours is in flight,
   * else after our queue drains (our own edit's answer may already be newer). Resolves once it is drawn.
   */
  async pushed(manifest: SceneManifest): Promise<boolean> {
    if (manifest.revision <= this.revision) return false; // our own edit's revision, echoed back
    if (this.phase !== 'idle' || this.queue.length > 0) {
      if (!this.deferred || manifest.revision > this.deferred.revision) this.deferred = manifest;
      return false;
    }
    this.phase = 'reloading';
    try {
      await this.adopt(manifest, 'remote', null);
    } finally {
      this.phase = 'idle';
    }
    return this.revision === manifest.revision;
  }

  private pump(): Promise<void> {
    this.pumping ??= this.drain().finally(() => {
      this.pumping = null;
    });
    return this.pumping;
  }

  private async drain(): Promise<void> {
    for (let op = this.queue.shift(); op; op = this.queue.shift()) {
      this.phase = 'sending';
      try {
        const asked = this.now();
        const answer = op.kind === 'move' ? await this.server.moveObject(op.id, this.revision, op.transform) : await this.server.undo(this.revision);
        await this.adopt(answer.scene, op.kind === 'move' ? 'edit' : 'undo', op.sentAt, this.now() - asked);
        if (op.kind === 'undo') this.onMessage?.({ kind: 'undone', text: `Undone: the scene is at revision ${answer.revision}.` });
        else if (answer.clamped) this.onMessage?.({ kind: 'clamped', text: `Placed by the server: ${answer.clamped}.` });
      } catch (err) {
        if (err instanceof EditConflict) {
          // what is still queued was made on the old revision too
          this.queue.length = 0;
          this.onMessage?.({ kind: 'conflict', text: `Someone else edited this scene (now revision ${err.revision}); it was reloaded. Make your edit again.` });
          await this.reload('conflict', op.sentAt).catch((e: unknown) => this.failed(e, null));
        } else {
          this.failed(err, op);
        }
      }
    }
    this.phase = 'idle';
    const deferred = this.deferred;
    this.deferred = null;
    if (deferred) await this.pushed(deferred).catch((e: unknown) => this.failed(e, null));
  }

  private failed(err: unknown, op: Op | null): void {
    const why = err instanceof Error ? err.message : String(err);
    if (op?.kind === 'move') {
      // back to where the server has it; later queued moves of the same object went with it
      for (let i = this.queue.length - 1; i >= 0; i--) {
        const q = this.queue[i];
        if (q.kind === 'move' && q.id === op.id) this.queue.splice(i, 1);
      }
      const back = this.confirmed.get(op.id);
      if (back) this.target.setTransform(op.id, back);
      this.onMessage?.({ kind: 'failed', text: `The move was not saved and was undone here: ${why}` });
    } else if (op?.kind === 'undo') {
      this.onMessage?.({ kind: 'failed', text: `Nothing was undone: ${why}` });
    } else {
      this.onMessage?.({ kind: 'failed', text: `The scene could not be reloaded: ${why}` });
    }
  }

  private async reload(source: RevisionSource, since: number | null): Promise<void> {
    const before = this.phase;
    this.phase = 'reloading';
    try {
      await this.adopt(await this.server.manifest(), source, since);
    } finally {
      this.phase = before === 'reloading' ? 'idle' : before;
    }
  }

  private async adopt(manifest: SceneManifest, source: RevisionSource, since: number | null, serverMs: number | null = null): Promise<void> {
    // polled: the server counts a revision when it commits it, and writes its scene.json a moment later,
    // so the file may still hold the revision shown: nothing to do, the next poll looks again
    if (source === 'remote' && manifest.revision <= this.revision) return;
    this.remember(manifest);
    const keep = new Set(this.queue.flatMap((op) => (op.kind === 'move' ? [op.id] : [])));
    await this.target.applyManifest(manifest, keep);
    this.revision = manifest.revision; // once it is shown: `revision` is what the page draws
    if (source === 'remote') this.onMessage?.({ kind: 'remote', text: `The scene changed elsewhere: revision ${manifest.revision} is shown.` });
    this.onRevision?.(manifest.revision, source, since === null ? null : this.now() - since, serverMs);
  }

  private remember(manifest: SceneManifest): void {
    this.confirmed = new Map(manifest.objects.map((o) => [o.id, { translation: [...o.transform.translation], rotation: [...o.transform.rotation], scale: o.transform.scale }]));
  }
}
