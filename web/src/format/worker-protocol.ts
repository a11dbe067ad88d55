/** Messages between the page and decode-worker.ts. */
import type { SplatData } from './splats';

export type WorkerRequest =
  | { id: number; type: 'url'; url: string }
  | { id: number; type: 'bytes'; name: string; bytes: ArrayBuffer };

export type WorkerReply =
  | { id: number; type: 'progress'; loaded: number; total: number }
  | { id: number; type: 'done'; splats: SplatData; bytes: number }
  | { id: number; type: 'error'; kind: 'format' | 'network' | 'internal'; message: string; field?: string };
