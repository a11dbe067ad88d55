import { readFileSync } from 'node:fs';
import { join } from 'node:path';
import { describe, expect, it } from 'vitest';
import { validateManifest } from '../format/manifest';
import { allocSplats, type SplatData } from '../format/splats';
import { REPO } from '../format/test-support';
import { Scene, shadowId, type SplatSink, type SplatSource } from '../scene/scene';
import { applySync, FileTags, planSync } from './scene-sync';

const example = validateManifest(JSON.parse(readFileSync(join(REPO, 'shared-formats', 'examples', 'scene.json'), 'utf8')));
const FOLDER = '/scenes/s-1/';

class Sink implements SplatSink {
  models = new Map<number, boolean>();
  uploads: number[] = [];
  released: { start: number; count: number }[] = [];
  private next = 0;
  setModel(index: number, _m: ArrayLike<number>, visible: boolean): void {
    this.models.set(index, visible);
  }
  upload(s: SplatData, model: number) {
    this.uploads.push(model);
    this.next += s.count;
    return { start: this.next - s.count, count: s.count };
  }
  release(range: { start: number; count: number }): void {
    this.released.push(range);
  }
}
class Source implements SplatSource {
  fetched: string[] = [];
  async loadUrl(url: string) {
    this.fetched.push(url);
    return { splats: allocSplats(3, 0), bytes: 48 };
  }
}

async function loaded() {
  const sink = new Sink();
  const source = new Source();
  const scene = Scene.fromManifest(example, FOLDER, sink);
  await scene.load(source);
  source.fetched.length = 0;
  return { sink, source, scene };
}

describe('planSync / applySync', () => {
  it('a moved object is a model update: nothing is fetched', async () => {
    const { sink, source, scene } = await loaded();
    const next = structuredClone(example);
    next.revision++;
    const obj = next.objects[0];
    obj.transform.translation = [9, 8, 7];
    const plan = planSync(scene.entries, next, FOLDER, new Set(), new Set());
    expect(plan).toEqual({ update: [{ id: obj.id, transform: obj.transform, visible: true }], refetch: [], add: [], drop: [] });
    await applySync(scene, source, plan);
    expect(scene.find(obj.id).transform.translation).toEqual([9, 8, 7]);
    expect(source.fetched).toEqual([]);
    expect(sink.uploads.length).toBe(scene.entries.length); // only the first load's
  });

  it('an object still being edited keeps its optimistic transform; visibility still follows the revision', async () => {
    const { scene } = await loaded();
    const next = structuredClone(example);
    next.objects[0].transform.translation = [1, 1, 1];
    next.objects[0].visible = false;
    const plan = planSync(scene.entries, next, FOLDER, new Set(), new Set([next.objects[0].id]));
    expect(plan.update).toEqual([{ id: next.objects[0].id, transform: null, visible: false }]);
  });

  it('re-fetches exactly the files renamed or rewritten (new ETag), into a fresh model, hiding the old one', async () => {
    const { sink, source, scene } = await loaded();
    const next = structuredClone(example);
    const layer = next.layers[0];
    const obj = next.objects[0];
    obj.file = 'objects/renamed.spz';
    const rewritten = FOLDER + layer.file;
    const plan = planSync(scene.entries, next, FOLDER, new Set([rewritten]), new Set());
    expect(plan.refetch.map((r) => r.url).sort()).toEqual([FOLDER + 'objects/renamed.spz', rewritten].sort());
    const oldModel = scene.find(layer.id).model;
    await applySync(scene, source, plan);
    expect(source.fetched.sort()).toEqual(plan.refetch.map((r) => r.url).sort());
    const e = scene.find(layer.id);
    expect(e.model).not.toBe(oldModel);
    expect(sink.models.get(oldModel)).toBe(false);
    expect(sink.models.get(e.model)).toBe(true);
    expect(scene.find(obj.id).url).toBe(FOLDER + 'objects/renamed.spz');
  });

  it('loads an object a revision adds; one it drops leaves the scene and its splats are released', async () => {
    const { sink, source, scene } = await loaded();
    const next = structuredClone(example);
    const dropped = next.objects.pop()!;
    next.objects.push({ ...structuredClone(dropped), id: 'obj-new', file: 'objects/new.spz', shadow: undefined });
    const plan = planSync(scene.entries, next, FOLDER, new Set(), new Set());
    expect(plan.add.map((a) => a.id)).toEqual(['obj-new']);
    const droppedRanges = scene.entries.filter((e) => e.id === dropped.id || e.owner === dropped.id).map((e) => e.range);
    await applySync(scene, source, plan);
    expect(scene.find('obj-new').status).toBe('ready');
    expect(source.fetched).toEqual([FOLDER + 'objects/new.spz']);
    // the dropped object was re-added under a new id: the old id is gone, hidden, and its range released
    expect(plan.drop).toEqual(dropped.shadow ? [dropped.id, shadowId(dropped.id)] : [dropped.id]); // with its shadow
    expect(scene.entries.some((e) => e.id === dropped.id || e.owner === dropped.id)).toBe(false);
    expect(droppedRanges.every((r) => r !== null)).toBe(true);
    expect(sink.released).toEqual(droppedRanges);
  });
});

describe('contact shadows', () => {
  it('a move with a new shadow file re-fetches the shadow only; the shadow stays hidden while its object is still queued', async () => {
    const withShadow = validateManifest({ ...structuredClone(example), objects: example.objects.map((o, i) => (i === 0 ? { ...structuredClone(o), shadow: { file: 'shadows/a-1.spz', splat_count: 3 } } : structuredClone(o))) });
    const sink = new Sink();
    const source = new Source();
    const scene = Scene.fromManifest(withShadow, FOLDER, sink);
    const obj = withShadow.objects[0];
    const shadow = scene.find(shadowId(obj.id));
    expect([shadow.kind, shadow.owner, shadow.url]).toEqual(['shadow', obj.id, FOLDER + 'shadows/a-1.spz']);
    await scene.load(source);
    source.fetched.length = 0;
    // hiding the object hides its shadow
    scene.setVisible(obj.id, false);
    expect(scene.find(shadowId(obj.id)).visible).toBe(false);
    scene.setVisible(obj.id, true);
    const next = structuredClone(withShadow);
    next.objects[0].transform.translation = [3, 0, -1];
    next.objects[0].shadow = { file: 'shadows/a-2.spz', splat_count: 3 };
    scene.setVisible(shadowId(obj.id), false, false); // the editor hid it during the drag
    const kept = planSync(scene.entries, next, FOLDER, new Set(), new Set([obj.id]));
    expect(kept.update).toEqual([]);
    const plan = planSync(scene.entries, next, FOLDER, new Set(), new Set());
    expect(plan.refetch).toEqual([{ id: shadowId(obj.id), url: FOLDER + 'shadows/a-2.spz' }]);
    const oldShadow = scene.find(shadowId(obj.id)).range;
    const oldModel = scene.find(shadowId(obj.id)).model;
    await applySync(scene, source, plan);
    expect(source.fetched).toEqual([FOLDER + 'shadows/a-2.spz']);
    // the old file's splats: hidden, then released to the renderer (which reclaims them)
    expect([sink.models.get(oldModel), sink.released]).toEqual([false, [oldShadow]]);
    expect(scene.find(shadowId(obj.id)).visible).toBe(true);
    expect(sink.models.get(scene.find(shadowId(obj.id)).model)).toBe(true);
    expect(scene.find(obj.id).transform.translation).toEqual([3, 0, -1]);
  });

  it('the validator refuses a shadow file used twice, naming the field', () => {
    const bad = structuredClone(example) as unknown as { objects: { file: string; shadow?: unknown }[] };
    bad.objects[0].shadow = { file: bad.objects[0].file, splat_count: 1 };
    expect(() => validateManifest(bad)).toThrow(/objects\[0\]\.shadow\.file/);
  });
});

describe('FileTags', () => {
  it('reports a file as changed when its ETag changes or its HEAD fails, not on the first look', async () => {
    const tags: Record<string, string | null> = { '/a': '"1"', '/b': '"1"' };
    const fetcher = (async (url: string) => {
      const t = tags[url];
      return t === null ? new Response(null, { status: 500 }) : new Response(null, { status: 200, headers: { ETag: t } });
    }) as unknown as typeof fetch;
    const ft = new FileTags(fetcher);
    expect([...(await ft.refresh(['/a', '/b']))]).toEqual([]);
    tags['/a'] = '"2"';
    tags['/b'] = null;
    expect([...(await ft.refresh(['/a', '/b']))].sort()).toEqual(['/a', '/b']); // '/b' may have been rewritten: fetched again
    tags['/b'] = '"1"';
    expect([...(await ft.refresh(['/a', '/b']))]).toEqual([]); // its last known tag again: unchanged
    const offline = new FileTags((async () => { throw new TypeError('network'); }) as unknown as typeof fetch);
    expect([...(await offline.refresh(['/a']))]).toEqual([]); // never seen: nothing to compare (the first load fetches it)
  });
});
