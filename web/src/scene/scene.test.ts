import { readFileSync } from 'node:fs';
import { join } from 'node:path';
import { describe, expect, it } from 'vitest';
import { REPO } from '../format/test-support';
import { validateManifest } from '../format/manifest';
import { LoadError, type LoadProgress } from '../format/splat-loader';
import { allocSplats, type SplatData } from '../format/splats';
import { Scene, transformMatrix, type SplatSink, type SplatSource } from './scene';

// the example as a format version 1 bundle (no levels of detail: lod-stream.test.ts has those)
const example = JSON.parse(readFileSync(join(REPO, 'shared-formats', 'examples', 'scene.json'), 'utf8'));
for (const l of example.layers) delete l.lod;
example.format_version = 1;
const manifest = validateManifest(example);

class FakeSink implements SplatSink {
  models = new Map<number, { matrix: number[]; visible: boolean }>();
  uploads: { model: number; count: number }[] = [];
  setModel(index: number, matrix: ArrayLike<number>, visible: boolean): void {
    this.models.set(index, { matrix: Array.from(matrix), visible });
  }
  upload(splats: SplatData, model: number) {
    this.uploads.push({ model, count: splats.count });
    return { start: 0, count: splats.count };
  }
}

class FakeSource implements SplatSource {
  constructor(private readonly counts: Record<string, number | Error>) {}
  async loadUrl(url: string, onProgress?: (p: LoadProgress) => void) {
    const c = this.counts[url];
    onProgress?.({ loaded: 10, total: 100 });
    await new Promise((r) => setTimeout(r, 1));
    if (c instanceof Error) throw c;
    return { splats: allocSplats(c, 0), bytes: c * 16 };
  }
}

function apply(m: number[], p: number[]): number[] {
  return [0, 1, 2].map((r) => m[r] * p[0] + m[4 + r] * p[1] + m[8 + r] * p[2] + m[12 + r]);
}

describe('transformMatrix', () => {
  it('is x -> s R x + t, as the Python bundle loader applies object transforms', () => {
    // 90 degrees about +Y takes +X to -Z
    const half = Math.SQRT1_2;
    const m = Array.from(transformMatrix({ translation: [1, 2, 3], rotation: [0, half, 0, half], scale: 2 }));
    const near = (v: number[]) => v.map((x) => Number(x.toFixed(5)) + 0);
    expect(near(apply(m, [1, 0, 0]))).toEqual([1, 2, 1]); // 2 * (0, 0, -1) + t
    expect(near(apply(m, [0, 1, 0]))).toEqual([1, 4, 3]);
    expect(near(apply(m, [0, 0, 0]))).toEqual([1, 2, 3]);
    expect(m[15]).toBe(1);
  });
});

describe('Scene', () => {
  it('makes one model per layer (by order) and per object, with the manifest transforms and visibility', () => {
    const sink = new FakeSink();
    const scene = Scene.fromManifest(manifest, '/scenes/s/', sink);
    expect(scene.entries.map((e) => [e.kind, e.id, e.model, e.url])).toEqual([
      ['layer', 'layer-0', 0, '/scenes/s/layers/layer-0.spz'],
      ['layer', 'layer-1', 1, '/scenes/s/layers/layer-1.spz'],
      ['object', 'obj-sofa', 2, '/scenes/s/objects/obj-sofa.spz'],
      ['shadow', 'obj-sofa/shadow', 3, '/scenes/s/shadows/obj-sofa-0123456789ab.spz'],
    ]);
    expect(sink.models.get(0)!.matrix).toEqual(Array.from(transformMatrix({ translation: [0, 0, 0], rotation: [0, 0, 0, 1], scale: 1 })));
    const sofa = sink.models.get(2)!.matrix;
    expect(sofa.slice(12, 15).map((v) => Number(v.toFixed(4)))).toEqual([0, -1.6, -2.2]);
    expect(scene.progress.splatsExpected).toBe(158000 + 1200); // the sofa's contact shadow counts too
  });

  it('uploads each file as it arrives, aggregates progress, and keeps going past a failed file', async () => {
    const sink = new FakeSink();
    const scene = Scene.fromManifest(manifest, '/s/', sink);
    const changes: number[] = [];
    scene.onChange = (s) => changes.push(s.progress.filesDone);
    await scene.load(new FakeSource({
      '/s/layers/layer-0.spz': 120,
      '/s/layers/layer-1.spz': new LoadError('network', 'HTTP 404'),
      '/s/objects/obj-sofa.spz': 8,
      '/s/shadows/obj-sofa-0123456789ab.spz': 4,
    }));
    expect(sink.uploads.sort((a, b) => a.model - b.model)).toEqual([{ model: 0, count: 120 }, { model: 2, count: 8 }, { model: 3, count: 4 }]);
    expect(scene.failures.map((e) => e.id)).toEqual(['layer-1']);
    expect(scene.failures[0].error).toBeInstanceOf(LoadError);
    const p = scene.progress;
    expect([p.splatsLoaded, p.filesDone, p.files, p.bytesLoaded]).toEqual([132, 4, 4, 132 * 16 + 10]);
    expect(changes.at(-1)).toBe(4);
    expect(p.fraction).toBe(1);
    expect(Scene.fromManifest(manifest, '/s/', new FakeSink()).progress.fraction).toBe(0);
  });

  it('toggling or moving touches only the model, never re-uploads splats', async () => {
    const sink = new FakeSink();
    const scene = Scene.fromManifest(manifest, '/s/', sink);
    await scene.load(new FakeSource({ '/s/layers/layer-0.spz': 5, '/s/layers/layer-1.spz': 6, '/s/objects/obj-sofa.spz': 7 }));
    const uploads = sink.uploads.length;
    scene.setVisible('layer-1', false);
    expect(sink.models.get(1)!.visible).toBe(false);
    scene.setTransform('obj-sofa', { translation: [5, 0, 0], rotation: [0, 0, 0, 1], scale: 1 });
    expect(sink.models.get(2)!.matrix.slice(12, 15)).toEqual([5, 0, 0]);
    expect(sink.uploads.length).toBe(uploads);
    expect(() => scene.setVisible('nope', true)).toThrow(/no layer or object/);
  });

  it('a loose file is one layer named after the file', () => {
    const scene = Scene.fromFile('/files/My%20room.ply?x=1', new FakeSink());
    expect(scene.entries.map((e) => [e.kind, e.name, e.model])).toEqual([['layer', 'My room.ply', 0]]);
  });
});
