/**
 * Reclaiming the Gaussians of files a scene no longer shows (a re-baked shadow's old file, an entry a
 * revision dropped): both stores only append, so a released range leaves a hole; compaction moves the
 * live ranges down over the holes, in order, and rebases each Gaussian's SH index (Splat.shBase) by how
 * far its SH floats moved. The plan and this CPU implementation are shared by the WebGL2 store (which
 * keeps its splats in CPU arrays) and are the reference the WebGPU pass (compact/compact.ts) is checked against.
 */
import { NO_SH, SPLAT } from './gpu-layout';

/** One uploaded file's place in a store; compaction updates `start` / `shStart` in place. */
export interface LiveRange {
  start: number;
  count: number;
  /** first SH float of the range, and how many it has */
  shStart: number;
  shLength: number;
}

/** A live range's move: splats `src..src+count` to `dst`, SH floats `shSrc..+shLength` to `shDst`. */
export interface RangeMove {
  src: number;
  dst: number;
  count: number;
  shSrc: number;
  shDst: number;
  shLength: number;
}

export interface CompactionPlan {
  moves: RangeMove[];
  count: number;
  shFloats: number;
}

export const SPLAT_WORDS = SPLAT.size / 4;
export const SH_BASE_WORD = SPLAT.offsets.shBase / 4;

/** The moves that pack `live` (any order; disjoint) from 0 up, keeping their order in the store. */
export function planCompaction(live: readonly LiveRange[]): CompactionPlan {
  const ordered = [...live].sort((a, b) => a.start - b.start);
  const bySh = [...live].filter((r) => r.shLength > 0).sort((a, b) => a.shStart - b.shStart);
  const shDst = new Map<LiveRange, number>();
  let sh = 0;
  for (const r of bySh) {
    shDst.set(r, sh);
    sh += r.shLength;
  }
  let at = 0;
  const moves = ordered.filter((r) => r.count > 0).map((r) => {
    const move = { src: r.start, dst: at, count: r.count, shSrc: r.shStart, shDst: shDst.get(r) ?? 0, shLength: r.shLength };
    at += r.count;
    return move;
  });
  return { moves, count: at, shFloats: sh };
}

/** Apply `plan` to the ranges themselves (after the data moved). */
export function applyToRanges(live: readonly LiveRange[], plan: CompactionPlan): void {
  const bySrc = new Map(plan.moves.map((m) => [m.src, m]));
  for (const r of live) {
    const m = bySrc.get(r.start);
    if (m && r.count > 0) {
      r.start = m.dst;
      if (r.shLength > 0) r.shStart = m.shDst;
    } else {
      r.start = 0; // an empty range sits anywhere
    }
  }
}

/**
 * The reference: `words` (Splat structs as u32) and `sh` (floats) compacted in place by `plan`. Moves go
 * down only and in order, so copying forward never overwrites a range before it is copied.
 */
export function compactArrays(words: Uint32Array, sh: Float32Array, plan: CompactionPlan): void {
  for (const m of plan.moves) {
    words.copyWithin(m.dst * SPLAT_WORDS, m.src * SPLAT_WORDS, (m.src + m.count) * SPLAT_WORDS);
    const delta = m.shSrc - m.shDst;
    if (delta !== 0) {
      for (let i = 0; i < m.count; i++) {
        const k = (m.dst + i) * SPLAT_WORDS + SH_BASE_WORD;
        if (words[k] !== NO_SH) words[k] -= delta;
      }
    }
  }
  for (const m of [...plan.moves].sort((a, b) => a.shSrc - b.shSrc)) {
    if (m.shLength > 0) sh.copyWithin(m.shDst, m.shSrc, m.shSrc + m.shLength);
  }
}
