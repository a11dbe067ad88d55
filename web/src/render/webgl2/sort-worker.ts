/**
 * The WebGL2 path's sort worker: holds a copy of every Gaussian's position, model, scale and opacity,
 * applies the splat budget once per change of the splats / models / budget (not per frame), and answers
 * each view with the back-to-front order (depth-sort.ts). The page never sorts.
 */
import { sortByDepth, type SortInput, type SortModels } from './depth-sort';
import type { SortReply, SortRequest } from './sort-protocol';
import { budgetMask, splatScores } from './splat-budget';

let capacity = 0;
const input: SortInput = { positions: new Float32Array(0), models: new Uint32Array(0), alphas: new Float32Array(0), kept: null, count: 0 };
let scales = new Float32Array(0);
let models: SortModels = { matrices: new Float32Array(16), visible: new Uint8Array(1) };
let budget = Infinity;
let budgetStale = true;
let keptCount = 0;

function grow(need: number): void {
  if (need <= capacity) return;
  capacity = Math.max(need, Math.ceil(capacity * 1.5));
  const copy = <T extends Float32Array | Uint32Array>(old: T, make: (n: number) => T, per: number) => {
    const next = make(capacity * per);
    next.set(old.subarray(0, input.count * per));
    return next;
  };
  input.positions = copy(input.positions, (n) => new Float32Array(n), 3);
  input.models = copy(input.models, (n) => new Uint32Array(n), 1);
  input.alphas = copy(input.alphas, (n) => new Float32Array(n), 1);
  scales = copy(scales, (n) => new Float32Array(n), 3);
}

function applyBudget(): void {
  budgetStale = false;
  if (input.count <= budget) {
    input.kept = null;
    keptCount = input.count;
    return;
  }
  const modelScale = Array.from({ length: models.visible.length }, (_, m) => Math.hypot(models.matrices[m * 16], models.matrices[m * 16 + 1], models.matrices[m * 16 + 2]));
  input.kept = budgetMask(splatScores(scales, input.alphas, input.models, modelScale, input.count), budget);
  keptCount = Math.min(budget, input.count);
}

const post = (reply: SortReply, transfer: Transferable[] = []) => (self as unknown as Worker).postMessage(reply, transfer);

self.onmessage = (event: MessageEvent<SortRequest>) => {
  const m = event.data;
  try {
    if (m.type === 'splats') {
      grow(m.start + m.count);
      input.positions.set(m.positions, m.start * 3);
      scales.set(m.scales, m.start * 3);
      input.alphas.set(m.alphas, m.start);
      input.models.fill(m.model, m.start, m.start + m.count);
      input.count = Math.max(input.count, m.start + m.count);
      budgetStale = true;
    } else if (m.type === 'models') {
      // a moved object keeps its Gaussians' budget decision unless its scale changed (rare): recompute anyway, it is O(N)
      const scaleChanged = m.matrices.length !== models.matrices.length || m.matrices.some((v, i) => i % 16 < 3 && v !== models.matrices[i]);
      models = { matrices: m.matrices, visible: m.visible };
      if (scaleChanged) budgetStale = true;
    } else if (m.type === 'budget') {
      budget = m.budget;
      budgetStale = true;
    } else {
      const t = performance.now();
      if (budgetStale) applyBudget();
      const { order, count } = sortByDepth(input, models, m.view, m.near, m.keyBits);
      post({ type: 'order', id: m.id, order, count, sortMs: performance.now() - t, kept: keptCount, total: input.count }, [order.buffer]);
    }
  } catch (err) {
    post({ type: 'error', message: (err as Error).message });
  }
};
