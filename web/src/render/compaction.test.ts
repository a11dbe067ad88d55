import { describe, expect, it } from 'vitest';
import { applyToRanges, compactArrays, planCompaction, SH_BASE_WORD, SPLAT_WORDS, type LiveRange } from './compaction';
import { NO_SH, SPLAT, packSplats } from './gpu-layout';
import { allocSplats } from '../format/splats';

/** A store as the WebGPU / WebGL2 stores fill it: files appended in turn, each with its SH after the last. */
function store(files: { count: number; degree: number; tag?: number }[]) {
  const ranges: LiveRange[] = [];
  const words: number[] = [];
  const sh: number[] = [];
  let start = 0;
  files.forEach((f, k) => {
    const s = allocSplats(f.count, f.degree);
    for (let i = 0; i < f.count; i++) {
      s.positions.set([f.tag ?? k, i, 0.5], i * 3);
      s.scales.set([0.1, 0.2, 0.3], i * 3);
      s.rotations.set([0, 0, 0, 1], i * 4);
    }
    s.sh.forEach((_, j) => (s.sh[j] = 1000 * (f.tag ?? k) + j));
    ranges.push({ start, count: f.count, shStart: sh.length, shLength: s.sh.length });
    words.push(...new Uint32Array(packSplats(s, k, sh.length)));
    sh.push(...s.sh);
    start += f.count;
  });
  return { ranges, words: Uint32Array.from(words), sh: Float32Array.from(sh) };
}

describe('compaction', () => {
  it('packs the live ranges in order, rebases SH indices, and equals the store built from the live files alone', () => {
    const files = [{ count: 5, degree: 1 }, { count: 3, degree: 0 }, { count: 4, degree: 2 }, { count: 2, degree: 0 }, { count: 6, degree: 1 }];
    const { ranges, words, sh } = store(files);
    const keep = [0, 2, 4];
    const live = keep.map((k) => ranges[k]);
    const plan = planCompaction(live);
    compactArrays(words, sh, plan);
    applyToRanges(live, plan);
    // the reference for the reference: the same files appended without the released ones
    const fresh = store(keep.map((k) => ({ ...files[k], tag: k })));
    expect(plan.count).toBe(fresh.words.length / SPLAT_WORDS);
    expect(plan.shFloats).toBe(fresh.sh.length);
    expect(Array.from(sh.subarray(0, plan.shFloats))).toEqual(Array.from(fresh.sh));
    // the model index of each splat is its original file's (k), so compare every word but the model
    const got = words.subarray(0, plan.count * SPLAT_WORDS);
    const modelWord = SPLAT.offsets.model / 4;
    for (let i = 0; i < got.length; i++) {
      if (i % SPLAT_WORDS === modelWord) continue;
      expect(got[i], `word ${i}`).toBe(fresh.words[i]);
    }
    expect(live.map((r) => [r.start, r.shStart])).toEqual(fresh.ranges.map((r) => [r.start, r.shStart]));
    // degree-0 splats keep "no SH"
    expect(got[(live[0].count + live[1].count) * SPLAT_WORDS - SPLAT_WORDS + SH_BASE_WORD]).not.toBe(NO_SH);
    const noSh = store([{ count: 2, degree: 0 }]).words[SH_BASE_WORD];
    expect(noSh).toBe(NO_SH);
  });

  it('nothing released: nothing moves; everything released: empty', () => {
    const { ranges, words, sh } = store([{ count: 3, degree: 1 }, { count: 2, degree: 0 }]);
    const before = words.slice();
    const plan = planCompaction(ranges);
    expect(plan.moves.map((m) => m.src - m.dst)).toEqual([0, 0]);
    compactArrays(words, sh, plan);
    expect(words).toEqual(before);
    expect(planCompaction([])).toEqual({ moves: [], count: 0, shFloats: 0 });
  });
});
