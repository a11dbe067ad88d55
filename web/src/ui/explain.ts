/** Failures in words a person understands: what went wrong and what to try. */
import { FormatError } from '../format/errors';
import { LoadError } from '../format/splat-loader';
import { WebGpuUnavailableError } from '../render/renderer';
import { WebGl2UnavailableError } from '../render/webgl2/webgl2-renderer';
import { ServerError } from './api';

export interface Explanation {
  kind: 'network' | 'format' | 'webgpu' | 'internal';
  title: string;
  detail: string;
}

export function explain(err: unknown): Explanation {
  if (err instanceof WebGpuUnavailableError) return { kind: 'webgpu', title: 'WebGPU is not available', detail: err.message };
  if (err instanceof WebGl2UnavailableError) return { kind: 'webgpu', title: 'This browser cannot draw 3D', detail: err.message };
  if (err instanceof LoadError && err.kind === 'network') return { kind: 'network', title: 'The file could not be downloaded', detail: `${err.message}. Check the address, or that the server is running.` };
  if (err instanceof LoadError && err.kind === 'format') {
    return { kind: 'format', title: 'This is not a splat file Strata can read', detail: `${err.message}. Supported: SPZ (versions 2–4), 3DGS PLY (binary), .splat.` };
  }
  if (err instanceof ServerError) {
    return err.status === 404
      ? { kind: 'network', title: 'There is no such scene', detail: `${err.message}. It may have been deleted; the home page lists the scenes there are.` }
      : { kind: 'network', title: 'The server could not give this scene', detail: `${err.message}${err.field ? ` (${err.field})` : ''}` };
  }
  if (err instanceof FormatError) return { kind: 'format', title: 'The scene description (scene.json) is damaged', detail: err.message };
  if (err instanceof TypeError && /fetch/i.test(err.message)) return { kind: 'network', title: 'The server could not be reached', detail: err.message };
  return { kind: 'internal', title: 'Something went wrong', detail: String((err as Error)?.message ?? err) };
}
