import { readFileSync } from 'node:fs';
import { join } from 'node:path';
import { describe, expect, it } from 'vitest';
import { REPO } from '../format/test-support';
import { validateManifest } from '../format/manifest';
import type { LoadProgress } from '../format/splat-loader';
import { allocSplats, type SplatData } from '../format/splats';
import { BLEND_MS, LodStreamer } from './lod-stream';
import { Scene, type SplatSink, type SplatSource } from './scene';

const manifest = validateManifest(JSON.parse(readFileSync(join(REPO, 'shared-formats', 'examples', 'scene.json'), 'utf8')));

class Sink implements SplatSink {
  models = new Map<number, { visible: boolean; fade: number }>();
  frames = 0;
  setModel(index: number, _m: ArrayLike<number>, visible: boolean, fade = 1): void {
    this.models.set(index, { visible, fade });
  }
  setFade(index: number, fade: number): void {
    this.models.get(index)!.fade = fade;
  }
  upload(splats: SplatData) {
    return { start: 0, count: splats.count };
  }
  requestFrame(): void {
    this.frames++;
  }
}

class Source implements SplatSource {
  order: string[] = [];
  constructor(private readonly counts: Map<string, number>) {}
  async loadUrl(url: string, onProgress?: (p: LoadProgress) => void) {
    this.order.push(url);
    const n = this.counts.get(url) ?? 10;
    onProgress?.({ loaded: n * 8, total: n * 16 });
    await new Promise((r) => setTimeout(r, 1));
    return { splats: allocSplats(n, 0), bytes: n * 16 };
  }
}

function setup(budget: number) {
  const counts = new Map<string, number>();
  for (const l of manifest.layers) {
    counts.set(`/s/${l.file}`, l.splat_count);
    for (const lv of l.lod?.levels ?? []) counts.set(`/s/${lv.file}`, lv.splat_count);
  }
  const sink = new Sink();
  const source = new Source(counts);
  const scene = Scene.fromManifest(manifest, '/s/', sink);
  let now = 0;
  const lod = new LodStreamer(scene, source, budget, () => ({ position: [0, 0, 0], focal: 600 }), sink);
  /** run steps 50 ms apart until settled */
  const run = async () => {
    const done = lod.settled();
    let finished = false;
    void done.then(() => (finished = true));
    for (let i = 0; i < 400 && !finished; i++) {
      now += 50;
      lod.step(now);
      await new Promise((r) => setTimeout(r, 2));
    }
    return finished;
  };
  return { sink, source, scene, lod, run, step: (ms: number) => lod.step((now += ms)) };
}

describe('LodStreamer', () => {
  it('loads the coarsest level first and shows it at once, then streams to the finest under a large budget', async () => {
    const { sink, source, scene, run } = setup(1e9);
    const layer = scene.find('layer-0');
    expect(layer.levels!.map((l) => l.splats)).toEqual([120000, 16000, 2200]);
    await scene.load(source);
    expect(source.order[0]).toBe('/s/layers/layer-0.lod2.spz'); // coarsest before anything finer
    expect(layer.levels![2].shown).toBe(true);
    expect(sink.models.get(layer.levels![2].model)!.visible).toBe(true);
    expect(await run()).toBe(true);
    // level by level, coarse to fine
    expect(source.order.filter((u) => u.includes('layer-0'))).toEqual(['/s/layers/layer-0.lod2.spz', '/s/layers/layer-0.lod1.spz', '/s/layers/layer-0.spz']);
    expect(layer.levels!.map((l) => l.shown)).toEqual([true, false, false]);
    expect(layer.levels!.map((l) => sink.models.get(l.model)!.visible)).toEqual([true, false, false]);
    expect(sink.models.get(layer.levels![0].model)!.fade).toBe(1);
  });

  it('keeps a tight budget by drawing a coarser level', async () => {
    const { scene, source, lod, run } = setup(60_000); // the other files hold 30,020 here
    await scene.load(source);
    expect(await run()).toBe(true);
    const layer = scene.find('layer-0');
    expect(layer.levels!.findIndex((l) => l.shown)).toBe(1);
    expect(lod.selected).toBe(30_020 + 16_000);
    expect(source.order).not.toContain('/s/layers/layer-0.spz'); // never fetched
  });

  it('blends a change of level: the new level fades in, then the old one out, both drawn meanwhile', async () => {
    const { sink, scene, source, lod, step } = setup(1e9);
    await scene.load(source);
    const layer = scene.find('layer-0');
    const [, mid, coarse] = layer.levels!;
    step(300); // selects, starts loading level 1
    await new Promise((r) => setTimeout(r, 10));
    step(10); // level 1 ready: the blend starts
    expect(mid.shown && coarse.shown).toBe(true);
    step(BLEND_MS / 4);
    expect(sink.models.get(mid.model)!.fade).toBeCloseTo(0.5, 5);
    expect(sink.models.get(coarse.model)!.fade).toBe(1);
    step(BLEND_MS / 2);
    expect(sink.models.get(mid.model)!.fade).toBe(1);
    expect(sink.models.get(coarse.model)!.fade).toBeCloseTo(0.5, 5);
    step(BLEND_MS);
    expect(coarse.shown).toBe(false);
    expect(sink.models.get(coarse.model)!.visible).toBe(false);
    expect(lod.active).toBe(true);
  });

  it('hides and moves every level with its entry', async () => {
    const { sink, scene, source, run } = setup(1e9);
    await scene.load(source);
    await run();
    const layer = scene.find('layer-0');
    scene.setVisible('layer-0', false);
    expect(layer.levels!.every((l) => !sink.models.get(l.model)!.visible)).toBe(true);
    scene.setVisible('layer-0', true);
    expect(sink.models.get(layer.levels![0].model)!.visible).toBe(true);
    expect(new Set(layer.levels!.map((l) => l.model)).size).toBe(3);
    expect(Math.min(...layer.levels!.slice(1).map((l) => l.model))).toBeGreaterThanOrEqual(scene.entries.length);
  });
});
