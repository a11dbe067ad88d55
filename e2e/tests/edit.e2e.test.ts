/**
 * Editing in the viewer (Chromium, software WebGPU, the real server): mouse drags on the canvas move objects
 * on their support planes, the server recomposes (snapping, contact shadow), and the page draws the new
 * revision as the Python reference rasteriser draws the recomposed scene; undo; two windows with a 409; a
 * failed edit reverts. Prints the edit round trip (drag release -> the server's revision drawn).
 */
import type { Page, Request } from 'playwright-core';
import { beforeAll, describe, expect, inject, it } from 'vitest';
import { launchPage, usePage } from '../src/browser';
import { project, readEditScenes, renderReference, type EditScenes } from '../src/edit-scenes';
import { drag, editState, entryOf, openEditor, waitRevision, type EditState, type Editor, type Transform, type Vec3 } from '../src/editor';
import { camFragment, psnr, readCanvas } from '../src/viewer';

const base = inject('baseUrl');
const dataDir = inject('dataDir');
const W = 256;
const H = 192;
const current = usePage({ viewport: { width: W, height: H }, deviceScaleFactor: 1 });
let page: Page;
let meta: EditScenes;

declare const window: { edit: Editor };
/** Open the scene at the test camera and wait for its editor. */
const openScene = (p: Page, id: string, ui = false) => openEditor(p, `${base}/scenes/${id}#${camFragment(meta.pose)}${ui ? '' : '&ui=0'}`);
const state = editState;

async function serverScene(id: string): Promise<{ revision: number; objects: { id: string; transform: Transform; shadow?: { file: string } | null }[] }> {
  return (await fetch(`${base}/scenes/${id}/scene.json`, { cache: 'no-store' })).json();
}

const crateCentre = (t: Transform): Vec3 => [t.translation[0], t.translation[1] + 0.25, t.translation[2]];
const closeTo = (a: readonly number[], b: readonly number[], eps: number) => a.every((v, i) => Math.abs(v - b[i]) <= eps);

beforeAll(() => {
  page = current();
  meta = readEditScenes(dataDir);
});

describe('dragging objects', () => {
  let sceneId: string;
  let original: Transform;
  let afterMove: Transform;

  it('a drag slides the crate on the floor: the server gets the edit, the new revision is drawn as the reference draws it, and a reload shows the same', async () => {
    sceneId = meta.scenes.drag;
    const first = await openScene(page, sceneId);
    expect(first.revision).toBe(1);
    const ref1 = renderReference(dataDir, sceneId);
    const db1 = psnr(await readCanvas(page), ref1.image);
    expect(db1).toBeGreaterThanOrEqual(30); // the scene with its contact shadow, before any edit
    original = entryOf(first, 'obj-crate').transform;
    const patches: Request[] = [];
    page.on('request', (r) => {
      if (r.method() === 'PATCH') patches.push(r);
    });
    const from = project(meta.pose, crateCentre(original), W, H);
    const to: [number, number] = [from[0] + 60, from[1] + 10];
    // the drag shows at once, before anything is sent
    await page.mouse.move(from[0], from[1]);
    await page.mouse.down();
    for (let k = 1; k <= 6; k++) await page.mouse.move(from[0] + 10 * k, from[1] + (10 * k) / 6);
    const during = await state(page);
    expect(during.selected).toBe('obj-crate');
    expect(entryOf(during, 'obj-crate').transform.translation[0]).toBeGreaterThan(original.translation[0] + 0.3);
    expect(entryOf(during, 'obj-crate/shadow').visible).toBe(false); // the old shadow is not dragged along
    expect(patches.length).toBe(0);
    await page.mouse.up();
    await waitRevision(page, 2);

    // what the server received: one PATCH on revision 1, the crate still on the floor
    expect(patches.length).toBe(1);
    const body = patches[0].postDataJSON() as { base_revision: number; transform: Transform };
    expect(body.base_revision).toBe(1);
    expect(body.transform.translation[1]).toBeCloseTo(-1.2, 6);
    const server = await serverScene(sceneId);
    expect(server.revision).toBe(2);
    const placed = server.objects.find((o) => o.id === 'obj-crate')!;
    const s2 = await state(page);
    afterMove = entryOf(s2, 'obj-crate').transform;
    expect(afterMove).toEqual(placed.transform); // the server's placement replaced the optimistic one
    expect(entryOf(s2, 'obj-crate/shadow').url).toBe(`/scenes/${sceneId}/${placed.shadow!.file}`); // the new shadow file
    expect(entryOf(s2, 'obj-crate/shadow').visible).toBe(true);
    // the grabbed point followed the cursor: the crate's centre moved on screen as the mouse did
    const [x0, y0] = project(meta.pose, crateCentre(original), W, H);
    const [x1, y1] = project(meta.pose, crateCentre(afterMove), W, H);
    expect(Math.abs(x1 - x0 - (to[0] - from[0]))).toBeLessThan(6);
    expect(Math.abs(y1 - y0 - (to[1] - from[1]))).toBeLessThan(6);

    // drawn where the reference rasteriser draws the recomposed scene (snapped crate, re-baked shadow)
    const ref2 = renderReference(dataDir, sceneId);
    expect(ref2.revision).toBe(2);
    const pixels = await readCanvas(page);
    const db2 = psnr(pixels, ref2.image);
    const dbOld = psnr(pixels, ref1.image);
    const ms = s2.roundTrips[0];
    console.log(`edit round trip (drag release -> revision 2 drawn, loopback, SwiftShader): ${ms.toFixed(0)} ms, of which the server's answer ${s2.serverTimes[0].toFixed(0)} ms; ` +
      `PSNR vs the recomposed scene's reference ${db2.toFixed(2)} dB (vs the scene before the edit ${dbOld.toFixed(2)} dB; before the edit ${db1.toFixed(2)} dB)`);
    expect(db2).toBeGreaterThanOrEqual(30);
    expect(dbOld).toBeLessThan(db2 - 4); // the match is to the moved crate, not the old image
    // the re-baked contact shadow is drawn where the reference puts it: where the shadow darkens the
    // reference, the canvas is nearer the image with it than the image without it
    const bare = renderReference(dataDir, sceneId, false).image;
    let shadowed = 0;
    let errWith = 0;
    let errWithout = 0;
    for (let i = 0; i < W * H; i++) {
      const lum = (img: Float32Array) => img[i * 3] + img[i * 3 + 1] + img[i * 3 + 2];
      if (lum(bare) - lum(ref2.image) < 0.06) continue; // not darkened by a shadow
      shadowed++;
      const got = (pixels.rgba[i * 4] + pixels.rgba[i * 4 + 1] + pixels.rgba[i * 4 + 2]) / 255;
      errWith += Math.abs(got - Math.min(3, lum(ref2.image)));
      errWithout += Math.abs(got - Math.min(3, lum(bare)));
    }
    console.log(`contact shadow: ${shadowed} px darkened; mean |canvas - reference| there ${(errWith / shadowed).toFixed(3)} with the shadow, ${(errWithout / shadowed).toFixed(3)} without`);
    expect(shadowed).toBeGreaterThan(30);
    expect(errWith).toBeLessThan(0.5 * errWithout);
    expect(s2.messages).toEqual([]);

    // a reload shows the same revision, drawn the same
    const reopened = await openScene(page, sceneId);
    expect(reopened.revision).toBe(2);
    expect(entryOf(reopened, 'obj-crate').transform).toEqual(placed.transform);
    expect(psnr(await readCanvas(page), ref2.image)).toBeGreaterThanOrEqual(30);
  });

  it('Shift+drag turns the crate about the floor normal; Ctrl+Z undoes on the server, turn first, then the move', async () => {
    await openScene(page, sceneId);
    const at = project(meta.pose, crateCentre(afterMove), W, H);
    await drag(page, at, [at[0] + 40, at[1]], 4, 'Shift');
    await waitRevision(page, 3);
    const turned = entryOf(await state(page), 'obj-crate').transform;
    // 40 px at 0.5 degrees per pixel, about +Y (dragging right turns clockwise seen from above)
    const half = (-20 * Math.PI) / 180 / 2;
    expect(closeTo(turned.rotation, [0, Math.sin(half), 0, Math.cos(half)], 1e-4)).toBe(true);
    expect(turned.translation[1]).toBeCloseTo(-1.2, 6);
    expect((await serverScene(sceneId)).objects.find((o) => o.id === 'obj-crate')!.transform).toEqual(turned);

    await page.keyboard.press('Control+KeyZ');
    await waitRevision(page, 4);
    let s = await state(page);
    expect(entryOf(s, 'obj-crate').transform).toEqual(afterMove);
    expect(s.messages.at(-1)?.kind).toBe('undone');
    expect(await page.textContent('#edit-message')).toContain('Undone');
    await page.keyboard.press('Control+KeyZ');
    await waitRevision(page, 5);
    s = await state(page);
    expect(entryOf(s, 'obj-crate').transform).toEqual(original);
    // the original shadow file again (the server names shadows by what they depend on)
    expect(entryOf(s, 'obj-crate/shadow').url).toBe(`/scenes/${sceneId}/${(await serverScene(sceneId)).objects.find((o) => o.id === 'obj-crate')!.shadow!.file}`);
    expect(psnr(await readCanvas(page), renderReference(dataDir, sceneId).image)).toBeGreaterThanOrEqual(30);
    console.log(`round trips (turn, undo, undo): ${s.roundTrips.map((v) => v.toFixed(0)).join(', ')} ms; server answers ${s.serverTimes.map((v) => v.toFixed(0)).join(', ')} ms`);
  });

  it('the picture (no support plane) slides on the wall behind it', async () => {
    const s0 = await openScene(page, sceneId);
    const t0 = entryOf(s0, 'obj-picture').transform;
    const at = project(meta.pose, t0.translation, W, H);
    await drag(page, at, [at[0] - 30, at[1] + 12]);
    await waitRevision(page, s0.revision + 1);
    const t1 = entryOf(await state(page), 'obj-picture').transform;
    expect(t1.translation[2]).toBeCloseTo(t0.translation[2], 6); // still on the wall (z = -7 + 0.03)
    expect(t1.translation[0]).toBeLessThan(t0.translation[0] - 0.3);
    expect(t1.translation[1]).toBeLessThan(t0.translation[1] - 0.1);
  });

  it('the VR controller ray drags like the mouse (the walkthrough\'s selection hook, driven with rays here)', async () => {
    const s0 = await openScene(page, sceneId);
    const t0 = entryOf(s0, 'obj-crate').transform;
    const grab = crateCentre(t0);
    type Ray = { origin: Vec3; dir: Vec3 };
    const rayTo = (p: Vec3): Ray => {
      const n = Math.hypot(...p);
      return { origin: [0, 0, 0], dir: p.map((v) => v / n) as Vec3 };
    };
    const drive = (steps: Vec3[]) => page.evaluate(([g, rays]) => {
      const l = (window as unknown as { strata: { viewer: { xr: { listener: { onSelect(id: string, ray: unknown, hit: unknown): void; onDrag(id: string, ray: unknown): void; onRelease(id: string, ray: unknown): void } } } } }).strata.viewer.xr.listener;
      l.onSelect('obj-crate', rays[0], { id: 'obj-crate', t: Math.hypot(...g), point: g, gaussian: 0 });
      for (const r of rays) l.onDrag('obj-crate', r);
      l.onRelease('obj-crate', rays[rays.length - 1]);
    }, [grab, steps.map(rayTo)] as [Vec3, Ray[]]);
    // a trigger press with the hand a few millimetres unsteady only selects
    await drive([grab, [grab[0] + 0.004, grab[1], grab[2]]]);
    let s = await state(page);
    expect([s.selected, s.revision, s.pending]).toEqual(['obj-crate', s0.revision, 0]);
    // a sweep of 0.5 m to the right, along the floor (the rays meet the drag plane 0.25 m above it)
    await drive([0.1, 0.2, 0.3, 0.4, 0.5].map((dx) => [grab[0] + dx, grab[1], grab[2]] as Vec3));
    await waitRevision(page, s0.revision + 1);
    s = await state(page);
    const t1 = entryOf(s, 'obj-crate').transform;
    expect(closeTo(t1.translation, [t0.translation[0] + 0.5, -1.2, t0.translation[2]], 1e-4)).toBe(true);
    expect((await serverScene(sceneId)).objects.find((o) => o.id === 'obj-crate')!.transform).toEqual(t1);
  });

  it('the object list selects too, and the selection is outlined over the view', async () => {
    await openScene(page, sceneId, true);
    await page.click('li[data-id="obj-picture"] button.select');
    expect((await state(page)).selected).toBe('obj-picture');
    await page.waitForFunction(() => document.querySelector('.viewer')!.getAttribute('data-selected') === 'obj-picture');
    const outlined = await page.evaluate(() => new Promise<number>((resolve) => requestAnimationFrame(() => {
      const c = document.querySelector<HTMLCanvasElement>('#edit-highlight')!;
      const d = c.getContext('2d')!.getImageData(0, 0, c.width, c.height).data;
      let n = 0;
      for (let i = 3; i < d.length; i += 4) if (d[i] > 0) n++;
      resolve(n);
    })));
    expect(outlined).toBeGreaterThan(40);
    await page.keyboard.press('Escape');
    expect((await state(page)).selected).toBeNull();
  });
});

describe('two windows on one scene', () => {
  it('an edit on a stale revision gets 409: the page says so and reloads; without the event stream later edits elsewhere arrive by polling', async () => {
    const id = meta.scenes.conflict;
    const other = await launchPage({ viewport: { width: W, height: H }, deviceScaleFactor: 1 });
    try {
      await openScene(page, id);
      await page.evaluate(() => {
        window.edit.setPush(false); // this window stays on revision 1: no pushes,
        window.edit.setPollInterval(0); // no polls
      });
      const s0 = await openScene(other.page, id);
      const crate = entryOf(s0, 'obj-crate').transform;
      const at = project(meta.pose, crateCentre(crate), W, H);
      await drag(other.page, at, [at[0] + 50, at[1]]);
      await waitRevision(other.page, 2);
      const theirs = entryOf(await state(other.page), 'obj-crate').transform;

      const statuses: number[] = [];
      page.on('response', (r) => {
        if (r.request().method() === 'PATCH') statuses.push(r.status());
      });
      await drag(page, at, [at[0] - 50, at[1]]);
      await page.waitForSelector('#edit-message[data-kind="conflict"]:not([hidden])');
      await waitRevision(page, 2);
      expect(statuses).toEqual([409]);
      expect(await page.textContent('#edit-message')).toContain('Someone else edited this scene');
      const mine = await state(page);
      expect(mine.revision).toBe(2);
      expect(entryOf(mine, 'obj-crate').transform).toEqual(theirs); // the other window's move, not ours
      expect(psnr(await readCanvas(page), renderReference(dataDir, id).image)).toBeGreaterThanOrEqual(30);

      // the fallback (no push stream), polling on: the other window's next edit shows here by itself
      await page.evaluate(() => window.edit.setPollInterval(200));
      const at2 = project(meta.pose, crateCentre(theirs), W, H);
      await drag(other.page, at2, [at2[0], at2[1] + 25]);
      await waitRevision(other.page, 3);
      await waitRevision(page, 3, 10_000);
      const seen = await state(page);
      expect(entryOf(seen, 'obj-crate').transform).toEqual(entryOf(await state(other.page), 'obj-crate').transform);
      expect(seen.messages.at(-1)?.kind).toBe('remote');
    } finally {
      await other.close();
    }
  });

  it('a failed edit puts the object back and shows the server\'s message', async () => {
    const id = meta.scenes.conflict;
    const s0 = await openScene(page, id);
    const before = entryOf(s0, 'obj-crate').transform;
    await page.route('**/api/scenes/*/objects/*', (route) =>
      route.fulfill({ status: 500, contentType: 'application/json', body: JSON.stringify({ error: { code: 'internal', message: 'the disk is full', field: null } }) }));
    try {
      const at = project(meta.pose, crateCentre(before), W, H);
      await drag(page, at, [at[0] + 40, at[1]]);
      await page.waitForSelector('#edit-message[data-kind="failed"]:not([hidden])');
      expect(await page.textContent('#edit-message')).toContain('the disk is full');
      const s = await state(page);
      expect(entryOf(s, 'obj-crate').transform).toEqual(before);
      expect(entryOf(s, 'obj-crate/shadow').visible).toBe(true);
      expect(s.revision).toBe(s0.revision);
      expect((await serverScene(id)).revision).toBe(s0.revision);
    } finally {
      await page.unroute('**/api/scenes/*/objects/*');
    }
  });
});
