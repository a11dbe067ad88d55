/**
 * The WebGL2 path's sort worker: the page sends the Gaussians as they load, the models when they change,
 * the budget, and views; each view is answered with the back-to-front order (sort-state.ts). The page
 * never sorts.
 */
import type { SortReply, SortRequest } from './sort-protocol';
import { SortState } from './sort-state';

const state = new SortState();
const post = (reply: SortReply, transfer: Transferable[] = []) => (self as unknown as Worker).postMessage(reply, transfer);

self.onmessage = (event: MessageEvent<SortRequest>) => {
  const m = event.data;
  try {
    if (m.type === 'splats') state.addSplats(m.start, m.model, m.positions, m.scales, m.rotations, m.alphas);
    else if (m.type === 'models') state.setModels(m.matrices, m.visible);
    else if (m.type === 'budget') state.setBudget(m.budget);
    else if (m.type === 'compact') state.compact(m.moves, m.count);
    else {
      const t = performance.now();
      const { order, count } = state.sort(m.view, m.near, m.keyBits, m.frusta);
      post({ type: 'order', id: m.id, order, count, sortMs: performance.now() - t, kept: state.kept, total: state.count }, [order.buffer]);
    }
  } catch (err) {
    post({ type: 'error', message: (err as Error).message });
  }
};
