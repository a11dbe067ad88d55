/** The edit endpoints (server/strata/api/openapi.json) as an EditServer over fetch. */
import { parseManifest, type SceneManifest } from '../format/manifest';
import type { Transform } from '../scene/scene';
import { EditConflict, EditFailed, type EditResponse, type EditServer } from './edit-session';

interface ErrorBody {
  error?: { code?: string; message?: string; field?: string | null };
  revision?: number;
}

/**
 * The edit token from a URL fragment (`#…&token=<what strata serve printed>`), and the fragment without it:
 * the page keeps the token for the tab (sessionStorage) and takes it out of the address, so a shared
 * `#cam=` link does not carry it.
 */
export function takeToken(hash: string): { token: string | null; hash: string } {
  const parts = hash.replace(/^#/, '').split('&').filter((p) => p);
  const found = parts.find((p) => p.startsWith('token='));
  if (!found) return { token: null, hash };
  const rest = parts.filter((p) => p !== found);
  return { token: decodeURIComponent(found.slice(6)) || null, hash: rest.length ? `#${rest.join('&')}` : '' };
}

export class HttpEditServer implements EditServer {
  private readonly api: string;

  constructor(
    readonly sceneId: string,
    /** the bundle's folder URL, ending in '/' */
    readonly folder: string,
    private readonly fetcher: typeof fetch = (...a) => fetch(...a),
    /** sent as 'Authorization: Bearer <token>' (a server reachable off loopback asks for it) */
    private readonly token: string | null = null,
  ) {
    this.api = `/api/scenes/${encodeURIComponent(sceneId)}`;
  }

  moveObject(id: string, baseRevision: number, transform: Transform): Promise<EditResponse> {
    return this.send('PATCH', `${this.api}/objects/${encodeURIComponent(id)}`, { base_revision: baseRevision, transform });
  }

  undo(baseRevision: number): Promise<EditResponse> {
    return this.send('POST', `${this.api}/undo`, { base_revision: baseRevision });
  }

  async revision(): Promise<number> {
    const r = await this.fetcher(this.api, { cache: 'no-store' });
    if (!r.ok) throw new EditFailed(`the server answered HTTP ${r.status} for the scene's revision`, r.status, null);
    const body = (await r.json()) as { revision?: unknown };
    if (typeof body.revision !== 'number') throw new EditFailed("the server's scene summary has no revision", r.status, null);
    return body.revision;
  }

  async manifest(): Promise<SceneManifest> {
    const r = await this.fetcher(`${this.folder}scene.json`, { cache: 'no-store' });
    if (!r.ok) throw new EditFailed(`scene.json: HTTP ${r.status}`, r.status, null);
    return parseManifest(new Uint8Array(await r.arrayBuffer()));
  }

  private async send(method: string, url: string, body: unknown): Promise<EditResponse> {
    let r: Response;
    try {
      const headers: Record<string, string> = { 'Content-Type': 'application/json' };
      if (this.token) headers.Authorization = `Bearer ${this.token}`;
      r = await this.fetcher(url, { method, headers, body: JSON.stringify(body) });
    } catch (err) {
      throw new EditFailed(`the server could not be reached (${(err as Error).message})`, null, null);
    }
    const data = (await r.json().catch(() => null)) as (ErrorBody & { revision?: number; scene?: unknown; clamped?: unknown }) | null;
    if (r.status === 409 && data?.error?.code === 'stale_revision' && typeof data.revision === 'number') {
      throw new EditConflict(data.revision, data.error.message ?? 'the scene changed');
    }
    if (r.status === 401) {
      throw new EditFailed(`this server asks for its edit token: open the page with #token=<the token \`strata serve\` printed>${this.token ? ' (the one given was refused)' : ''}`, 401, data?.error?.code ?? null);
    }
    if (!r.ok || !data) {
      const e = data?.error;
      const where = e?.field ? ` (${e.field})` : '';
      throw new EditFailed(`${e?.message ?? `HTTP ${r.status} ${r.statusText}`}${where}`, r.status, e?.code ?? null);
    }
    // the same checks as a fetched scene.json: a broken answer must not replace a good scene
    const scene = parseManifest(JSON.stringify(data.scene));
    return { revision: scene.revision, scene, clamped: typeof data.clamped === 'string' ? data.clamped : null };
  }
}
