import { readFileSync } from 'node:fs';
import { join } from 'node:path';
import { describe, expect, it } from 'vitest';
import { REPO } from '../format/test-support';
import { RevisionStream, type EventSourceLike } from './revision-stream';

const example = JSON.parse(readFileSync(join(REPO, 'shared-formats', 'examples', 'scene.json'), 'utf8')) as Record<string, unknown>;

/** An EventSource the test drives: open, server events, errors with the browser's readyState. */
class FakeSource implements EventSourceLike {
  readyState = 0;
  onopen: ((e: Event) => void) | null = null;
  onerror: ((e: Event) => void) | null = null;
  closed = false;
  private listeners = new Map<string, ((e: MessageEvent) => void)[]>();
  addEventListener(type: string, fn: (e: MessageEvent) => void): void {
    this.listeners.set(type, [...(this.listeners.get(type) ?? []), fn]);
  }
  close(): void {
    this.closed = true;
    this.readyState = 2;
  }
  emit(type: string, data: unknown): void {
    for (const fn of this.listeners.get(type) ?? []) fn(new MessageEvent(type, { data: typeof data === 'string' ? data : JSON.stringify(data) }));
  }
  open(): void {
    this.readyState = 1;
    this.onopen?.(new Event('open'));
  }
  fail(readyState: number): void {
    this.readyState = readyState;
    this.onerror?.(new Event('error'));
  }
}

function setup() {
  const sources: FakeSource[] = [];
  const stream = new RevisionStream('/api/scenes/s-1/events', (url) => {
    expect(url).toBe('/api/scenes/s-1/events');
    sources.push(new FakeSource());
    return sources[sources.length - 1];
  });
  const states: string[] = [];
  const revisions: number[] = [];
  stream.onState = (s) => states.push(s);
  stream.onRevision = (m) => revisions.push(m.revision);
  return { stream, sources, states, revisions };
}

describe('RevisionStream', () => {
  it('is live once open, passes each pushed scene.json on validated, and skips a malformed push', () => {
    const { stream, sources, states, revisions } = setup();
    stream.start();
    stream.start(); // once
    expect(sources.length).toBe(1);
    sources[0].open();
    expect(stream.state).toBe('live');
    sources[0].emit('revision', { scene_id: 's-1', revision: 7, status: 'ready', scene: { ...example, revision: 7 } });
    sources[0].emit('revision', 'not json');
    sources[0].emit('revision', { revision: 8, scene: { ...example, revision: 8, layers: 'none' } }); // fails the schema
    expect(revisions).toEqual([7]);
    expect(stream.received).toBe(1);
    // a dropped connection: the browser reconnects by itself (not live meanwhile: the editor polls)
    sources[0].fail(0);
    expect(stream.state).toBe('connecting');
    sources[0].open();
    // an HTTP error: the browser gives up
    sources[0].fail(2);
    expect(states).toEqual(['connecting', 'live', 'connecting', 'live', 'closed']);
  });

  it('a deleted scene ends the stream for good; stop closes the source', () => {
    const { stream, sources, states } = setup();
    let deleted = 0;
    stream.onDeleted = () => deleted++;
    stream.start();
    sources[0].open();
    sources[0].emit('deleted', { scene_id: 's-1' });
    expect([stream.state, deleted, sources[0].closed]).toEqual(['deleted', 1, true]);
    stream.stop();
    expect(stream.state).toBe('deleted');
    const other = setup();
    other.stream.start();
    other.stream.stop();
    expect([other.sources[0].closed, other.states]).toEqual([true, ['connecting', 'closed']]);
    expect(states).toEqual(['connecting', 'live', 'deleted']);
  });
});
