/**
 * The page side of the decode worker: one worker, many requests, promises in
 * and out, byte progress through a callback. Owns the worker: call destroy().
 */
import type { SplatData } from './splats';
import type { WorkerReply, WorkerRequest } from './worker-protocol';

export interface LoadProgress {
  loaded: number;
  total: number;
}

export class LoadError extends Error {
  override readonly name = 'LoadError';
  constructor(
    readonly kind: 'format' | 'network' | 'internal',
    message: string,
    readonly field?: string,
  ) {
    super(message);
  }
}

interface Pending {
  resolve: (v: { splats: SplatData; bytes: number }) => void;
  reject: (e: Error) => void;
  onProgress?: (p: LoadProgress) => void;
}

export class SplatLoader {
  private readonly worker = new Worker(new URL('./decode-worker.ts', import.meta.url), { type: 'module', name: 'splat-decoder' });
  private readonly pending = new Map<number, Pending>();
  private nextId = 1;

  constructor() {
    this.worker.onmessage = (event: MessageEvent<WorkerReply>) => {
      const reply = event.data;
      const p = this.pending.get(reply.id);
      if (!p) return;
      if (reply.type === 'progress') p.onProgress?.({ loaded: reply.loaded, total: reply.total });
      else {
        this.pending.delete(reply.id);
        if (reply.type === 'done') p.resolve({ splats: reply.splats, bytes: reply.bytes });
        else p.reject(new LoadError(reply.kind, reply.message, reply.field));
      }
    };
    this.worker.onerror = (event) => {
      for (const p of this.pending.values()) p.reject(new LoadError('internal', `decoder worker failed: ${event.message}`));
      this.pending.clear();
    };
  }

  loadUrl(url: string, onProgress?: (p: LoadProgress) => void): Promise<{ splats: SplatData; bytes: number }> {
    return this.request({ id: this.nextId++, type: 'url', url: new URL(url, location.href).href }, onProgress);
  }

  loadBytes(name: string, bytes: ArrayBuffer): Promise<{ splats: SplatData; bytes: number }> {
    return this.request({ id: this.nextId++, type: 'bytes', name, bytes }, undefined, [bytes]);
  }

  destroy(): void {
    this.worker.terminate();
    for (const p of this.pending.values()) p.reject(new LoadError('internal', 'loader destroyed'));
    this.pending.clear();
  }

  private request(msg: WorkerRequest, onProgress?: (p: LoadProgress) => void, transfer: Transferable[] = []) {
    return new Promise<{ splats: SplatData; bytes: number }>((resolve, reject) => {
      this.pending.set(msg.id, { resolve, reject, onProgress });
      this.worker.postMessage(msg, transfer);
    });
  }
}
