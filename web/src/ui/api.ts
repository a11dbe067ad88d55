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
  const response = await fetch(url, {
    method,
    headers: body === undefined ? {} : { 'Content-Type': 'application/json' },
    body: body === undefined ? undefined : JSON.stringify(body),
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
  createScene: (prompt: string, seed: number, width: number) =>
    call<{ job_id: string; scene_id: string }>('POST', '/api/scenes', { prompt, seed, width }),
  scenes: (limit = 24) => call<{ scenes: SceneSummary[]; total: number }>('GET', `/api/scenes?limit=${limit}`),
  scene: (id: string) => call<SceneSummary>('GET', `/api/scenes/${encodeURIComponent(id)}`),
  cancel: (jobId: string) => call<Job>('DELETE', `/api/jobs/${encodeURIComponent(jobId)}`),
};

/** Follow a job's Server-Sent Events until it ends; EventSource reconnects with Last-Event-ID by itself. */
export function followJob(jobId: string, onUpdate: (job: Job & { type: string }) => void): Promise<Job> {
  return new Promise((resolve) => {
    const source = new EventSource(`/api/jobs/${encodeURIComponent(jobId)}/events`);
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
