/**
 * A new revision's scene.json onto the scene already shown, re-fetching only what changed: transforms and
 * visibility are model updates (no splats move); a file is fetched again only when its name changed or the
 * server's ETag for it did (a recomposition may rewrite a file in place, e.g. re-baked contact shadows);
 * entries the revision added are loaded, entries it dropped leave the scene (their Gaussians released to the
 * renderer, as a replaced file's are).
 */
import type { SceneManifest } from '../format/manifest';
import { shadowId, type Scene, type SceneEntry, type SplatSource, type Transform } from '../scene/scene';

export interface ManifestEntry {
  kind: SceneEntry['kind'];
  id: string;
  name: string;
  file: string;
  visible: boolean;
  transform: Transform | null;
  splats: number;
  /** a shadow's object */
  owner: string | null;
}

export function manifestEntries(m: SceneManifest): ManifestEntry[] {
  return [
    ...[...m.layers].sort((a, b) => a.order - b.order).map((l) => ({ kind: 'layer' as const, id: l.id, name: l.name, file: l.file, visible: l.visible ?? true, transform: null, splats: l.splat_count, owner: null })),
    ...m.objects.map((o) => ({
      kind: 'object' as const, id: o.id, name: o.label, file: o.file, visible: o.visible ?? true, splats: o.splat_count, owner: null,
      transform: { translation: [...o.transform.translation], rotation: [...o.transform.rotation], scale: o.transform.scale } as Transform,
    })),
    ...m.objects.flatMap((o) => (o.shadow ? [{
      kind: 'shadow' as const, id: shadowId(o.id), name: `${o.label} (shadow)`, file: o.shadow.file, visible: o.visible ?? true, splats: o.shadow.splat_count, owner: o.id, transform: null,
    }] : [])),
  ];
}

export interface SyncPlan {
  /** entries whose transform or visibility changes */
  update: { id: string; transform: Transform | null; visible: boolean }[];
  /** entries whose file is fetched again (new name, or the same name with a new ETag) */
  refetch: { id: string; url: string }[];
  add: (ManifestEntry & { url: string })[];
  /** entries the revision no longer has: removed, their splats reclaimed */
  drop: string[];
}

export const sameTransform = (a: Transform, b: Transform) =>
  a.scale === b.scale && a.translation.every((v, i) => v === b.translation[i]) && a.rotation.every((v, i) => v === b.rotation[i]);

/**
 * What to do to show `next`: `current` the scene's entries, `folder` the bundle's URL folder, `changedUrls`
 * the file URLs whose ETag changed since they were fetched, `keep` objects whose optimistic transform stays.
 */
export function planSync(current: readonly SceneEntry[], next: SceneManifest, folder: string, changedUrls: ReadonlySet<string>, keep: ReadonlySet<string>): SyncPlan {
  const plan: SyncPlan = { update: [], refetch: [], add: [], drop: [] };
  const byId = new Map(current.map((e) => [e.id, e]));
  const seen = new Set<string>();
  for (const m of manifestEntries(next)) {
    const url = folder + m.file;
    const e = byId.get(m.id);
    seen.add(m.id);
    if (!e) {
      plan.add.push({ ...m, url });
      continue;
    }
    const transform = m.transform && !keep.has(m.id) && !sameTransform(m.transform, e.transform) ? m.transform : null;
    // a shadow stays hidden while its object is still being moved (it shows where the object was)
    const visible = m.owner && keep.has(m.owner) ? e.visible : m.visible;
    if (transform || visible !== e.visible) plan.update.push({ id: m.id, transform, visible });
    if (url !== e.url || changedUrls.has(url)) plan.refetch.push({ id: m.id, url });
  }
  for (const e of current) if (!seen.has(e.id)) plan.drop.push(e.id);
  return plan;
}

/** ETags of a bundle's files, to tell a rewritten file from an unchanged one (HEAD requests, in parallel). */
export class FileTags {
  private readonly tags = new Map<string, string | null>();

  constructor(private readonly fetcher: typeof fetch = (...a) => fetch(...a)) {}

  /** Record the current tags of `urls`; returns those whose tag differs from the one recorded before, and
   * those seen before whose HEAD failed now (or came without a tag): a rewritten file may hide behind a
   * failed HEAD, so it is fetched again -- and if the fetch fails too, applySync's failures say so. The
   * recorded tag stays, so the next good HEAD is compared with what was last known. */
  async refresh(urls: readonly string[]): Promise<Set<string>> {
    const changed = new Set<string>();
    await Promise.all(urls.map(async (url) => {
      const r = await this.fetcher(url, { method: 'HEAD', cache: 'no-store' }).catch(() => null);
      const tag = r?.ok ? r.headers.get('ETag') ?? r.headers.get('Last-Modified') : null;
      if (this.tags.has(url) && this.tags.get(url) !== tag) changed.add(url);
      if (tag !== null) this.tags.set(url, tag);
    }));
    return changed;
  }
}

/** Carry out a plan on the scene; resolves when every re-fetched / added file is drawn or has failed. */
export async function applySync(scene: Scene, loader: SplatSource, plan: SyncPlan, keep: ReadonlySet<string> = new Set()): Promise<string[]> {
  const failures: string[] = [];
  for (const u of plan.update) {
    if (u.transform) scene.setTransform(u.id, u.transform);
    // the entry's own flag only: a shadow has an entry of its own in the plan
    if (scene.find(u.id).visible !== u.visible) scene.setVisible(u.id, u.visible, false);
  }
  for (const id of plan.drop) scene.removeEntry(id);
  await Promise.all([
    ...plan.refetch.map((r) => scene.replaceFile(loader, r.id, r.url).catch((err: Error) => void failures.push(`${r.id}: ${err.message}`))),
    ...plan.add.map(async (a) => {
      scene.addEntry(a.kind, a.id, a.name, a.url, { visible: a.visible && !(a.owner && keep.has(a.owner)), expectedSplats: a.splats, owner: a.owner, ...(a.transform ? { transform: a.transform } : {}) });
      await scene.loadOne(loader, a.id);
      const e = scene.find(a.id);
      if (e.status === 'failed') failures.push(`${a.id}: ${e.error?.message ?? 'failed'}`);
    }),
  ]);
  return failures;
}
