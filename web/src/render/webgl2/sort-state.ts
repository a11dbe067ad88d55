/**
 * What the sort worker holds (sort-worker.ts is the message shell around it): a copy of every Gaussian's
 * position, model, scale and opacity, the models, and the splat budget's keep-mask. The mask is
 * recomputed only when the Gaussians, the budget or a model's scale changed since the last sort, so it
 * costs once per load (and per arriving file), never per frame; `budgetRuns` counts the recomputations.
 */
import { covariance6, sortByDepth, type CullFrustum, type KeyBits, type SortInput, type SortModels, type SortResult } from './depth-sort';
import { budgetMask, splatScores } from './splat-budget';

export class SortState {
  budgetRuns = 0;
  private capacity = 0;
  private readonly input: SortInput = { positions: new Float32Array(0), models: new Uint32Array(0), alphas: new Float32Array(0), kept: null, covariances: new Float32Array(0), count: 0 };
  private scales = new Float32Array(0);
  private models: SortModels = { matrices: new Float32Array(16), visible: new Uint8Array(1) };
  private budget = Infinity;
  private budgetStale = true;
  private keptCount = 0;

  get count(): number {
    return this.input.count;
  }

  /** Gaussians kept by the budget (as of the last sort) */
  get kept(): number {
    return this.keptCount;
  }

  addSplats(start: number, model: number, positions: Float32Array, scales: Float32Array, rotations: Float32Array, alphas: Float32Array): void {
    const count = alphas.length;
    this.grow(start + count);
    const cov = this.input.covariances!;
    for (let i = 0; i < count; i++) covariance6(scales.subarray(i * 3, i * 3 + 3), rotations.subarray(i * 4, i * 4 + 4), cov, (start + i) * 6);
    this.input.positions.set(positions, start * 3);
    this.scales.set(scales, start * 3);
    this.input.alphas.set(alphas, start);
    this.input.models.fill(model, start, start + count);
    this.input.count = Math.max(this.input.count, start + count);
    this.budgetStale = true;
  }

  /** The page's store was compacted: move each (src, dst, count) range down, in order (moves only go down). */
  compact(moves: Uint32Array, count: number): void {
    const per: [Float32Array | Uint32Array, number][] = [[this.input.positions, 3], [this.scales, 3], [this.input.covariances!, 6], [this.input.alphas, 1], [this.input.models, 1]];
    for (let k = 0; k + 2 < moves.length; k += 3) {
      const [src, dst, n] = [moves[k], moves[k + 1], moves[k + 2]];
      for (const [a, w] of per) a.copyWithin(dst * w, src * w, (src + n) * w);
    }
    this.input.count = count;
    this.budgetStale = true;
  }

  setModels(matrices: Float32Array, visible: Uint8Array): void {
    // moving or hiding an object keeps the budget's choice; a change of scale changes its Gaussians' scores
    const before = modelScales(this.models.matrices);
    const after = modelScales(matrices);
    const scaleChanged = before.length !== after.length || after.some((v, i) => v !== before[i]);
    // the budget counts shown models only (level-of-detail levels are hidden and shown as the camera moves)
    const shownChanged = visible.length !== this.models.visible.length || visible.some((v, i) => v !== this.models.visible[i]);
    this.models = { matrices, visible };
    if (scaleChanged || shownChanged) this.budgetStale = true;
  }

  setBudget(budget: number): void {
    if (budget !== this.budget) this.budgetStale = true;
    this.budget = budget;
  }

  sort(view: ArrayLike<number>, near: number, keyBits: KeyBits, frusta?: CullFrustum[]): SortResult {
    if (this.budgetStale) this.applyBudget();
    return sortByDepth(this.input, this.models, view, near, keyBits, frusta);
  }

  private applyBudget(): void {
    this.budgetStale = false;
    this.budgetRuns++;
    const n = this.input.count;
    const { models, visible } = { models: this.input.models, visible: this.models.visible };
    let shown = 0;
    for (let i = 0; i < n; i++) if (visible[models[i]]) shown++;
    if (shown <= this.budget) {
      this.input.kept = null;
      this.keptCount = shown;
      return;
    }
    // hidden models' Gaussians score 0, below every shown one (the sort skips them anyway)
    const scales = modelScales(this.models.matrices).map((s, m) => (visible[m] ? s : 0));
    this.input.kept = budgetMask(splatScores(this.scales, this.input.alphas, models, scales, n), this.budget);
    this.keptCount = this.budget;
  }

  private grow(need: number): void {
    if (need <= this.capacity) return;
    this.capacity = Math.max(need, Math.ceil(this.capacity * 1.5));
    const n = this.input.count;
    const copy = <T extends Float32Array | Uint32Array>(old: T, next: T, per: number) => {
      next.set(old.subarray(0, n * per));
      return next;
    };
    this.input.positions = copy(this.input.positions, new Float32Array(this.capacity * 3), 3);
    this.input.models = copy(this.input.models, new Uint32Array(this.capacity), 1);
    this.input.alphas = copy(this.input.alphas, new Float32Array(this.capacity), 1);
    this.scales = copy(this.scales, new Float32Array(this.capacity * 3), 3);
    this.input.covariances = copy(this.input.covariances!, new Float32Array(this.capacity * 6), 6);
  }
}

/** Each model's uniform scale: the length of its matrix's first column. */
function modelScales(matrices: Float32Array): number[] {
  return Array.from({ length: matrices.length / 16 }, (_, k) => Math.hypot(matrices[k * 16], matrices[k * 16 + 1], matrices[k * 16 + 2]));
}
