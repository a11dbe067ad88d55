/** Typed calls to the Strata server (field names as in server/strata/api/openapi.json). */

export interface ApiErrorBody {
  error: { code: string; message: string; field: string | null };
}

export interface Job {
  job_id: string;
  scene_id: string;
  kind: 'generate' | 'import';
  status: 'queued' | 'running' | 'done' | 'failed' | 'cancelled';
  stage: string;
  progress: number;
  error: string | null;
}

export interface SceneSummary {
  scene_id: string;
  prompt: string;
  seed: number;
  settings: Record<string, unknown>;
  status: 'pending' | 'ready' | 'failed';
  revision: number;
  created_at: number;
  panorama?: string;
}

export interface Backend {
  id: string;
  label: string;
  offline: boolean;
}

/** GET /api/backends: what a New scene form can offer, and what an uploaded panorama must be. */
export interface Backends {
  panorama: Backend[];
  default: string;
  upload: { formats: string[]; aspect: number; aspect_tolerance?: number; min_width: number; max_width: number; max_bytes: number };
}

/** POST /api/interpret: what the offline generator reads in a prompt and builds for a seed (before any job). */
export interface KindCount {
  kind: string;
  count: number;
  words?: string;
}

export interface Interpretation {
  scene_type: string;
  indoor: boolean;
  scene_from: string;
  objects: KindCount[];
  excluded: string[];
  empty: boolean;
  styles?: string[];
  mapped: { word: string; to: string; via: string[]; source: 'vocabulary' | 'wordnet' }[];
  not_buildable: { words: string; what: string; negated: boolean }[];
  ignored: string[];
  nonsense?: boolean;
  added: KindCount[];
  added_why?: string;
  built: KindCount[];
  notes: string[];
}

export class ServerError extends Error {
  override readonly name = 'ServerError';
  constructor(
    readonly status: number,
    readonly code: string,
    message: string,
    readonly field: string | null,
  ) {
    super(message);
  }
}

async function call<T>(method: string, url: string, body?: unknown): Promise<T> {
  const form = body instanceof FormData;
  const response = await fetch(url, {
    method,
    // a FormData body sets its own multipart/form-data boundary
    headers: body === undefined || form ? {} : { 'Content-Type': 'application/json' },
    body: body === undefined ? undefined : form ? body : JSON.stringify(body),
  });
  if (response.status === 204) return undefined as T;
  const data = await response.json().catch(() => null);
  if (!response.ok) {
    const e = (data as ApiErrorBody | null)?.error;
    throw new ServerError(response.status, e?.code ?? 'http_error', e?.message ?? `HTTP ${response.status}`, e?.field ?? null);
  }
  return data as T;
}

export const api = {
  createScene: (prompt: string, seed: number, width: number, backend?: string) =>
    call<{ job_id: string; scene_id: string }>('POST', '/api/scenes', { prompt, seed, width, ...(backend ? { backend } : {}) }),
  /** multipart/form-data with parts `image` and (when given) `prompt`; the job builds the layered bundle from it. */
  uploadPanorama: (image: Blob, filename: string, prompt: string) => {
    const form = new FormData();
    form.append('image', image, filename);
    if (prompt) form.append('prompt', prompt);
    return call<{ job_id: string; scene_id: string }>('POST', '/api/scenes', form);
  },
  backends: () => call<Backends>('GET', '/api/backends'),
  interpret: (prompt: string, seed: number) =>
    call<{ prompt: string; seed: number; interpretation: Interpretation }>('POST', '/api/interpret', { prompt, seed }),
  scenes: (limit = 24) => call<{ scenes: SceneSummary[]; total: number }>('GET', `/api/scenes?limit=${limit}`),
  scene: (id: string) => call<SceneSummary>('GET', `/api/scenes/${encodeURIComponent(id)}`),
  cancel: (jobId: string) => call<Job>('DELETE', `/api/jobs/${encodeURIComponent(jobId)}`),
};

/**
 * Follow a job's Server-Sent Events until it ends; EventSource reconnects with Last-Event-ID by itself.
 * Rejects only when the browser gives up on the stream (the server answered with an error, not a dropped line).
 */
export function followJob(jobId: string, onUpdate: (job: Job & { type: string }) => void): Promise<Job> {
  return new Promise((resolve, reject) => {
    const source = new EventSource(`/api/jobs/${encodeURIComponent(jobId)}/events`);
    source.onerror = () => {
      if (source.readyState === EventSource.CLOSED) reject(new Error('the connection to the server was lost while the scene was being made'));
    };
    const handle = (event: MessageEvent) => {
      const job = JSON.parse(event.data) as Job & { type: string };
      onUpdate(job);
      if (job.type === 'done' || job.type === 'failed' || job.type === 'cancelled') {
        source.close();
        resolve(job);
      }
    };
    for (const type of ['queued', 'running', 'progress', 'done', 'failed', 'cancelled']) source.addEventListener(type, handle);
  });
}
