/**
 * Revisions pushed (Chromium, the real server): two windows on one scene, polling off in the watching one;
 * an edit in the other reaches it through the scene's event stream (GET /api/scenes/<id>/events) with no
 * request of its own but the changed files, is drawn as the reference rasteriser draws the recomposed
 * scene, and the file it replaced leaves the GPU store. A stream closed and opened again catches up.
 */
import type { Page } from 'playwright-core';
import { beforeAll, describe, expect, inject, it } from 'vitest';
import { launchPage, usePage } from '../src/browser';
import { project, readEditScenes, renderReference, type EditScenes } from '../src/edit-scenes';
import { drag, editState, entryOf, openEditor, waitRevision, type EditState, type Editor, type Transform, type Vec3 } from '../src/editor';
import { camFragment, psnr, readCanvas, viewerState } from '../src/viewer';

const base = inject('baseUrl');
const dataDir = inject('dataDir');
const W = 256;
const H = 192;
const current = usePage({ viewport: { width: W, height: H }, deviceScaleFactor: 1 });
let page: Page;
let meta: EditScenes;

declare const window: { edit: Editor };
const openScene = (p: Page, id: string, renderer = '') =>
  openEditor(p, `${base}/scenes/${id}${renderer ? `?renderer=${renderer}` : ''}#${camFragment(meta.pose)}&ui=0`);
const state = editState;
const crateCentre = (t: Transform): Vec3 => [t.translation[0], t.translation[1] + 0.25, t.translation[2]];

/** Splats the scene's entries hold now (a replaced file's old splats are not among them). */
async function liveSplats(p: Page, id: string): Promise<number> {
  const scene = await (await fetch(`${base}/scenes/${id}/scene.json`, { cache: 'no-store' })).json() as
    { layers: { splat_count: number }[]; objects: { splat_count: number; shadow?: { splat_count: number } | null }[] };
  return scene.layers.reduce((n, l) => n + l.splat_count, 0) + scene.objects.reduce((n, o) => n + o.splat_count + (o.shadow?.splat_count ?? 0), 0);
}

beforeAll(() => {
  page = current();
  meta = readEditScenes(dataDir);
});

describe('the WebGPU store compaction', () => {
  it('equals its CPU reference word for word: splats packed, SH indices rebased, SH floats moved', async () => {
    await page.goto(`${base}/`);
    await page.waitForFunction(() => (window as unknown as { strata?: unknown }).strata !== undefined);
    for (const [files, seed] of [[12, 1], [30, 2]]) {
      const c = await page.evaluate(([f, s]) => (window as unknown as { strata: { compactCheck(f: number, s: number): Promise<Record<string, number>> } }).strata.compactCheck(f, s), [files, seed]);
      console.log(`GPU compaction: ${c.files} files (SH degrees 0-3), ${c.released} released, ${c.splatsBefore} -> ${c.splatsAfter} splats, ${c.shFloatsAfter} SH floats kept; mismatches ${c.splatMismatches} / ${c.shMismatches}`);
      expect(c.released).toBeGreaterThan(0);
      expect(c.splatsAfter).toBeLessThan(c.splatsBefore);
      expect(c.shFloatsAfter).toBeGreaterThan(0);
      expect([c.splatMismatches, c.shMismatches]).toEqual([0, 0]);
    }
  });
});

describe.each([['webgpu', 'sync'], ['webgl2', 'sync_webgl2']] as const)('revisions pushed to other windows (%s)', (renderer, scene) => {
  it('an edit in one window is drawn in the other by push alone: no poll, no scene.json fetch, only the changed file; its old file leaves the GPU store', async () => {
    const id = meta.scenes[scene];
    const other = await launchPage({ viewport: { width: W, height: H }, deviceScaleFactor: 1 });
    try {
      await openScene(page, id, renderer);
      expect(await page.getAttribute('.viewer', 'data-renderer')).toBe(renderer);
      await page.evaluate(() => window.edit.setPollInterval(0)); // polling off: only a push can bring a revision
      await page.waitForFunction(() => window.edit.state().sync === 'push');
      const requests: string[] = [];
      page.on('request', (r) => requests.push(`${r.method()} ${new URL(r.url()).pathname}`));
      const loadedBefore = (await viewerState(page)).splatsLoaded;
      expect(loadedBefore).toBe(await liveSplats(page, id));

      const s0 = await openScene(other.page, id);
      const crate = entryOf(s0, 'obj-crate').transform;
      const at = project(meta.pose, crateCentre(crate), W, H);
      // when each window has revision 2 drawn (wall clock, one machine), watched from inside the pages
      const drawnAt = (p: Page) => p.evaluate(() => new Promise<number>((resolve) => {
        const t = setInterval(() => {
          const s = window.edit.state();
          if (s.revision >= 2 && s.pending === 0) {
            clearInterval(t);
            resolve(Date.now());
          }
        }, 5);
      }));
      const watched = [drawnAt(other.page), drawnAt(page)];
      await drag(other.page, at, [at[0] + 50, at[1] + 8]);
      const released = Date.now();
      await waitRevision(other.page, 2);
      await waitRevision(page, 2, 10_000);
      const [theirsDrawn, oursDrawn] = await Promise.all(watched);
      const seen = await state(page);
      const theirs = await state(other.page);
      expect(entryOf(seen, 'obj-crate').transform).toEqual(entryOf(theirs, 'obj-crate').transform);
      expect(entryOf(seen, 'obj-crate/shadow').url).toBe(entryOf(theirs, 'obj-crate/shadow').url); // the re-baked shadow file
      expect(seen.revisions.at(-1)).toEqual({ revision: 2, source: 'remote' });
      expect(seen.messages.at(-1)?.kind).toBe('remote');
      expect(seen.sync).toBe('push');
      // what this window asked for: HEADs for ETags and the new shadow file; never the scene summary (a poll) or scene.json
      const gets = requests.filter((r) => r.startsWith('GET '));
      expect(gets.filter((r) => r === `GET /api/scenes/${id}` || r.endsWith('/scene.json'))).toEqual([]);
      expect(gets).toEqual([`GET ${entryOf(seen, 'obj-crate/shadow').url}`]);
      // drawn as the reference draws the recomposed scene
      const db = psnr(await readCanvas(page), renderReference(dataDir, id).image);
      console.log(`${renderer}: drag release -> revision drawn in the editing window ${theirsDrawn - released} ms, in the other window (pushed) ${oursDrawn - released} ms ` +
        `(loopback, SwiftShader, two browsers on 2 shared cores); PSNR vs reference ${db.toFixed(2)} dB`);
      expect(db).toBeGreaterThanOrEqual(30);
      // the old shadow's splats were reclaimed: the store holds exactly the current files' splats
      await page.waitForFunction((n) => (window as unknown as { strata: { viewer: { state(): { splatsLoaded: number } } } }).strata.viewer.state().splatsLoaded === n,
        await liveSplats(page, id), { timeout: 5_000 });
      expect(psnr(await readCanvas(page), renderReference(dataDir, id).image)).toBeGreaterThanOrEqual(30); // and still drawn right

      // a stream closed (the window missed a revision) and opened again catches up at once
      await page.evaluate(() => window.edit.setPush(false));
      const at2 = project(meta.pose, crateCentre(entryOf(theirs, 'obj-crate').transform), W, H);
      await drag(other.page, at2, [at2[0] - 30, at2[1]]);
      await waitRevision(other.page, 3);
      expect((await state(page)).revision).toBe(2);
      await page.evaluate(() => window.edit.setPush(true));
      await waitRevision(page, 3, 10_000);
      expect(entryOf(await state(page), 'obj-crate').transform).toEqual(entryOf(await state(other.page), 'obj-crate').transform);
    } finally {
      await other.close();
    }
  });
});
