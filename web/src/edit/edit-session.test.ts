import { readFileSync } from 'node:fs';
import { join } from 'node:path';
import { describe, expect, it } from 'vitest';
import { validateManifest, type SceneManifest } from '../format/manifest';
import { REPO } from '../format/test-support';
import type { Transform } from '../scene/scene';
import { EditConflict, EditFailed, EditSession, type EditResponse, type EditServer, type EditTarget } from './edit-session';

const example = validateManifest(JSON.parse(readFileSync(join(REPO, 'shared-formats', 'examples', 'scene.json'), 'utf8')));
const OBJ = example.objects[0].id;

/** A server with the real one's rules: edits on a stale base revision are refused with the current revision. */
class FakeServer implements EditServer {
  manifestNow: SceneManifest = structuredClone(example);
  log: string[] = [];
  history: SceneManifest[] = [];
  failNext: EditFailed | null = null;
  /** the server's recomposition: where a move ends up (snapping) */
  snap = (t: Transform): Transform => ({ ...t, translation: [Math.min(t.translation[0], 10), 0, t.translation[2]] });
  private gates: (() => void)[] = [];
  hold = false;

  private async gate(): Promise<void> {
    if (this.hold) await new Promise<void>((r) => this.gates.push(r));
  }
  release(): void {
    for (const g of this.gates.splice(0)) g();
  }
  async moveObject(id: string, base: number, transform: Transform): Promise<EditResponse> {
    this.log.push(`move ${id} @${base}`);
    await this.gate();
    if (this.failNext) {
      const f = this.failNext;
      this.failNext = null;
      throw f;
    }
    if (base !== this.manifestNow.revision) throw new EditConflict(this.manifestNow.revision, 'stale');
    this.history.push(structuredClone(this.manifestNow));
    const next = structuredClone(this.manifestNow);
    next.revision++;
    const placed = this.snap(transform);
    next.objects.find((o) => o.id === id)!.transform = placed;
    this.manifestNow = next;
    return { revision: next.revision, scene: structuredClone(next), clamped: placed.translation[0] !== transform.translation[0] ? 'off the floor: moved to its edge' : null };
  }
  async undo(base: number): Promise<EditResponse> {
    this.log.push(`undo @${base}`);
    await this.gate();
    if (base !== this.manifestNow.revision) throw new EditConflict(this.manifestNow.revision, 'stale');
    const back = this.history.pop();
    if (!back) throw new EditFailed('there is no edit to undo', 409, 'nothing_to_undo');
    this.manifestNow = { ...back, revision: this.manifestNow.revision + 1 };
    return { revision: this.manifestNow.revision, scene: structuredClone(this.manifestNow) };
  }
  async revision(): Promise<number> {
    return this.manifestNow.revision;
  }
  async manifest(): Promise<SceneManifest> {
    this.log.push('manifest');
    return structuredClone(this.manifestNow);
  }
  /** someone else's edit */
  elsewhere(id: string, transform: Transform): void {
    this.manifestNow = structuredClone(this.manifestNow);
    this.manifestNow.revision++;
    this.manifestNow.objects.find((o) => o.id === id)!.transform = transform;
  }
}

/** The scene as drawn: transforms by object, and the manifests applied (with the kept ids). */
class FakeTarget implements EditTarget {
  shown = new Map<string, Transform>(example.objects.map((o) => [o.id, structuredClone(o.transform)]));
  applied: { revision: number; keep: string[] }[] = [];
  setTransform(id: string, t: Transform): void {
    this.shown.set(id, t);
  }
  async applyManifest(m: SceneManifest, keep: ReadonlySet<string>): Promise<void> {
    for (const o of m.objects) if (!keep.has(o.id)) this.shown.set(o.id, structuredClone(o.transform));
    this.applied.push({ revision: m.revision, keep: [...keep] });
  }
}

const moved = (x: number, y = 0.5): Transform => ({ translation: [x, y, -2], rotation: [0, 0, 0, 1], scale: 1 });

function setup() {
  const server = new FakeServer();
  const target = new FakeTarget();
  let clock = 0;
  const session = new EditSession(structuredClone(example), server, target, () => (clock += 10));
  const messages: string[] = [];
  session.onMessage = (m) => messages.push(m.kind);
  return { server, target, session, messages };
}

describe('EditSession', () => {
  it('shows a move at once, sends it on the current revision, then shows where the server put it', async () => {
    const { server, target, session } = setup();
    const rev = example.revision;
    server.hold = true;
    const done = session.move(OBJ, moved(1.5));
    expect(target.shown.get(OBJ)!.translation).toEqual([1.5, 0.5, -2]); // optimistic, before any answer
    expect(session.phase).toBe('sending');
    expect(session.pending).toBe(1);
    server.release();
    await done;
    expect(server.log).toEqual([`move ${OBJ} @${rev}`]);
    expect(target.shown.get(OBJ)!.translation).toEqual([1.5, 0, -2]); // the server's snapped place
    expect(session.revision).toBe(rev + 1);
    expect(session.confirmedTransform(OBJ)!.translation).toEqual([1.5, 0, -2]);
    expect(session.phase).toBe('idle');
  });

  it('sends edits one at a time, each on the revision the previous one made; a queued object keeps its optimistic place', async () => {
    const { server, target, session } = setup();
    const rev = example.revision;
    server.hold = true;
    const first = session.move(OBJ, moved(1));
    const second = session.move(OBJ, moved(2));
    expect(target.shown.get(OBJ)!.translation[0]).toBe(2);
    server.release();
    await new Promise((r) => setTimeout(r, 0));
    // the first answer arrived while the second was queued: the object was not pulled back to x = 1
    expect(target.applied[0]).toEqual({ revision: rev + 1, keep: [OBJ] });
    expect(target.shown.get(OBJ)!.translation[0]).toBe(2);
    server.release();
    await Promise.all([first, second]);
    expect(server.log).toEqual([`move ${OBJ} @${rev}`, `move ${OBJ} @${rev + 1}`]);
    expect(target.shown.get(OBJ)!.translation).toEqual([2, 0, -2]);
    expect(session.revision).toBe(rev + 2);
  });

  it('a 409 (someone else edited) reloads the current revision, says so, and drops what was queued on the old one', async () => {
    const { server, target, session, messages } = setup();
    const rev = example.revision;
    server.elsewhere(OBJ, moved(-3, 0));
    server.hold = true;
    const a = session.move(OBJ, moved(1));
    const b = session.move(OBJ, moved(2));
    server.release();
    await Promise.all([a, b]);
    expect(server.log).toEqual([`move ${OBJ} @${rev}`, 'manifest']);
    expect(messages).toEqual(['conflict']);
    expect(session.revision).toBe(rev + 1);
    expect(target.shown.get(OBJ)!.translation).toEqual([-3, 0, -2]); // the other editor's move
    expect(session.pending).toBe(0);
  });

  it('a failed edit puts the object back where the server has it, with the server\'s message', async () => {
    const { server, target, session, messages } = setup();
    const before = structuredClone(example.objects[0].transform);
    server.failNext = new EditFailed('transform.translation: |coordinate| must be <= 10000 m', 400, 'bad_edit');
    let text = '';
    session.onMessage = (m) => {
      messages.push(m.kind);
      text = m.text;
    };
    await session.move(OBJ, moved(1e5));
    expect(messages).toEqual(['failed']);
    expect(text).toContain('must be <= 10000 m');
    expect(target.shown.get(OBJ)).toEqual(before);
    expect(session.revision).toBe(example.revision);
    // and the next edit goes through
    await session.move(OBJ, moved(1));
    expect(session.revision).toBe(example.revision + 1);
  });

  it('undo asks the server (on the current revision) and shows the revision it makes; nothing to undo is a message', async () => {
    const { server, target, session, messages } = setup();
    const before = structuredClone(example.objects[0].transform);
    await session.move(OBJ, moved(1));
    await session.undo();
    expect(server.log.at(-1)).toBe(`undo @${example.revision + 1}`);
    expect(session.revision).toBe(example.revision + 2);
    expect(target.shown.get(OBJ)).toEqual(before);
    await session.undo();
    expect(messages).toEqual(['undone', 'failed']);
    expect(session.revision).toBe(example.revision + 2);
  });

  it('poll loads a newer revision made elsewhere, and leaves it while an edit of ours is in flight', async () => {
    const { server, target, session, messages } = setup();
    expect(await session.poll()).toBe(false);
    server.elsewhere(OBJ, moved(4, 0));
    expect(await session.poll()).toBe(true);
    expect(target.shown.get(OBJ)!.translation).toEqual([4, 0, -2]);
    expect(messages).toEqual(['remote']);
    server.hold = true;
    const pending = session.move(OBJ, moved(5));
    server.elsewhere(OBJ, moved(6, 0));
    expect(await session.poll()).toBe(false); // ours first: its answer (a 409 here) settles it
    server.release();
    await pending;
    expect(messages).toEqual(['remote', 'conflict']);
    expect(target.shown.get(OBJ)!.translation).toEqual([6, 0, -2]);
  });

  it('a pushed revision is drawn with no request; our own revision echoed back is ignored; one pushed mid-edit waits for the queue', async () => {
    const { server, target, session, messages } = setup();
    server.elsewhere(OBJ, moved(4, 0));
    expect(await session.pushed(structuredClone(server.manifestNow))).toBe(true);
    expect(server.log).toEqual([]); // the push carried scene.json: nothing fetched
    expect(target.shown.get(OBJ)!.translation).toEqual([4, 0, -2]);
    expect([session.revision, messages]).toEqual([example.revision + 1, ['remote']]);
    await session.move(OBJ, moved(5));
    expect(await session.pushed(structuredClone(server.manifestNow))).toBe(false); // the echo of our own edit
    expect(target.applied.length).toBe(2);
    // someone else's revision arrives while ours is in flight, and ours then fails: theirs is shown after it
    server.hold = true;
    server.failNext = new EditFailed('the disk is full', 500, 'internal');
    const pending = session.move(OBJ, moved(7));
    await Promise.resolve();
    server.elsewhere(OBJ, moved(8, 0));
    expect(await session.pushed(structuredClone(server.manifestNow))).toBe(false);
    expect(target.shown.get(OBJ)!.translation).toEqual([7, 0.5, -2]); // still ours, optimistic
    server.release();
    await pending;
    expect(target.shown.get(OBJ)!.translation).toEqual([8, 0, -2]);
    expect(session.revision).toBe(server.manifestNow.revision);
    expect(messages).toEqual(['remote', 'failed', 'remote']);
    // a stale push (older than what is shown) changes nothing
    const before = target.applied.length;
    expect(await session.pushed({ ...structuredClone(example), revision: 1 })).toBe(false);
    expect(target.applied.length).toBe(before);
  });

  it('says why the server placed an object elsewhere than asked', async () => {
    const { server, target, session, messages } = setup();
    await session.move(OBJ, moved(50));
    expect(messages).toEqual(['clamped']);
    expect(target.shown.get(OBJ)!.translation).toEqual([10, 0, -2]);
    await session.move(OBJ, moved(5));
    expect(messages).toEqual(['clamped']); // a move that lands where asked says nothing
  });

  it('a poll that finds the new revision counted but its scene.json not yet written shows nothing, and looks again', async () => {
    const { server, target, session, messages } = setup();
    const written = structuredClone(server.manifestNow);
    server.elsewhere(OBJ, moved(7, 0));
    const counted = server.manifestNow;
    server.manifestNow = { ...written, revision: written.revision }; // the file as it still is
    server.revision = async () => counted.revision;
    expect(await session.poll()).toBe(true);
    expect(session.revision).toBe(example.revision);
    expect(messages).toEqual([]);
    expect(target.applied).toEqual([]);
    server.manifestNow = counted; // written now
    expect(await session.poll()).toBe(true);
    expect(session.revision).toBe(counted.revision);
    expect(target.shown.get(OBJ)!.translation).toEqual([7, 0, -2]);
    expect(messages).toEqual(['remote']);
  });

  it('counts a reload under way as pending, and shows the new revision number only once it is drawn', async () => {
    const server = new FakeServer();
    let release = () => {};
    const seen: number[] = [];
    const session: EditSession = new EditSession(structuredClone(example), server, {
      setTransform: () => {},
      applyManifest: () => new Promise<void>((r) => {
        seen.push(session.revision, session.pending);
        release = r;
      }),
    });
    server.elsewhere(OBJ, moved(2, 0));
    const polled = session.poll();
    await new Promise((r) => setTimeout(r, 0));
    expect(seen).toEqual([example.revision, 1]); // drawing: still the old number, and not settled
    release();
    await polled;
    expect([session.revision, session.pending]).toEqual([example.revision + 1, 0]);
  });

  it('reports the round trip of each edit (release -> revision applied)', async () => {
    const { session } = setup();
    const times: (number | null)[] = [];
    session.onRevision = (_r, source, ms, serverMs) => times.push(source === 'edit' ? ms : -1, serverMs);
    await session.move(OBJ, moved(1));
    // the fake clock ticks 10 per reading: the release (10), asked (20), answered (30), drawn (40)
    expect(times).toEqual([30, 10]);
  });
});
