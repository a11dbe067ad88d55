/** Messages between the WebGL2 renderer and its sort worker (sort-worker.ts). */
import type { CullFrustum, KeyBits } from './depth-sort';

export type SortRequest =
  /** one uploaded file's Gaussians (model space), appended at `start` */
  | { type: 'splats'; start: number; count: number; model: number; positions: Float32Array; scales: Float32Array; rotations: Float32Array; alphas: Float32Array }
  /** every model's matrix and visibility (small: sent whole on any change) */
  | { type: 'models'; matrices: Float32Array; visible: Uint8Array }
  | { type: 'budget'; budget: number }
  /** the page compacted its store (render/compaction.ts): (src, dst, count) triples, in order; `count` Gaussians remain */
  | { type: 'compact'; moves: Uint32Array; count: number }
  /** sort for `view`, keeping what the shader would draw in any of `frusta`; `id` comes back with the order */
  | { type: 'view'; id: number; view: Float32Array; near: number; keyBits: KeyBits; frusta: CullFrustum[] };

export type SortReply =
  | { type: 'order'; id: number; order: Uint32Array; count: number; sortMs: number; kept: number; total: number }
  | { type: 'error'; message: string };
