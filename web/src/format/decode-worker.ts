/**
 * Web Worker: fetch (with byte progress) and decode a splat file off the main
 * thread; the typed arrays come back as transferables (no copy).
 */
import { decodeSplatFile } from './decode';
import { FormatError } from './errors';
import { splatBuffers } from './splats';
import type { WorkerReply, WorkerRequest } from './worker-protocol';

const post = (reply: WorkerReply, transfer: Transferable[] = []) => (self as unknown as Worker).postMessage(reply, transfer);

async function fetchBytes(id: number, url: string): Promise<Uint8Array> {
  let response: Response;
  try {
    response = await fetch(url);
  } catch (err) {
    throw Object.assign(new Error(`could not reach ${url} (${(err as Error).message})`), { kind: 'network' });
  }
  if (!response.ok) throw Object.assign(new Error(`${url}: HTTP ${response.status} ${response.statusText}`), { kind: 'network' });
  const total = Number(response.headers.get('content-length') ?? 0);
  const reader = response.body!.getReader();
  const chunks: Uint8Array[] = [];
  let loaded = 0;
  for (;;) {
    const { done, value } = await reader.read();
    if (done) break;
    chunks.push(value);
    loaded += value.length;
    post({ id, type: 'progress', loaded, total });
  }
  const out = new Uint8Array(loaded);
  let offset = 0;
  for (const c of chunks) {
    out.set(c, offset);
    offset += c.length;
  }
  return out;
}

self.onmessage = async (event: MessageEvent<WorkerRequest>) => {
  const { id } = event.data;
  try {
    const bytes = event.data.type === 'url' ? await fetchBytes(id, event.data.url) : new Uint8Array(event.data.bytes);
    const name = event.data.type === 'url' ? new URL(event.data.url, self.location.href).pathname : event.data.name;
    const splats = await decodeSplatFile(bytes, name);
    post({ id, type: 'done', splats, bytes: bytes.length }, splatBuffers(splats));
  } catch (err) {
    const e = err as Error & { kind?: string };
    const kind = err instanceof FormatError ? 'format' : (e.kind ?? 'internal');
    const field = err instanceof FormatError ? err.field : undefined;
    post({ id, type: 'error', kind: kind as 'format' | 'network' | 'internal', message: e.message, field });
  }
};
