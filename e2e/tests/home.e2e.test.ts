/** The home page against the real server: create a scene from a prompt or an uploaded panorama, watch its progress, land on it. */
import { deflateSync } from 'node:zlib';
import type { Page, Request } from 'playwright-core';
import { beforeAll, describe, expect, inject, it } from 'vitest';
import { usePage } from '../src/browser';

const base = inject('baseUrl');
const current = usePage();
let page: Page;

beforeAll(async () => {
  page = current();
});

const CRC = Array.from({ length: 256 }, (_, n) => {
  let c = n;
  for (let k = 0; k < 8; k++) c = c & 1 ? 0xedb88320 ^ (c >>> 1) : c >>> 1;
  return c >>> 0;
});

function chunk(type: string, data: Buffer): Buffer {
  const body = Buffer.concat([Buffer.from(type, 'ascii'), data]);
  let crc = 0xffffffff;
  for (const byte of body) crc = CRC[(crc ^ byte) & 0xff]! ^ (crc >>> 8);
  const out = Buffer.alloc(body.length + 8);
  out.writeUInt32BE(data.length, 0);
  body.copy(out, 4);
  out.writeUInt32BE((crc ^ 0xffffffff) >>> 0, body.length + 4);
  return out;
}

/** An RGB PNG: a sky gradient over a floor, with a few coloured blocks standing on it (so there is something to lift). */
function panoramaPng(width: number, height: number): Buffer {
  const rows: Buffer[] = [];
  for (let y = 0; y < height; y++) {
    const row = Buffer.alloc(1 + width * 3);
    for (let x = 0; x < width; x++) {
      const v = y / height;
      let rgb = v < 0.5 ? [90 + 100 * v, 140 + 80 * v, 230] : [120 - 60 * (v - 0.5), 95 - 40 * (v - 0.5), 70];
      const block = Math.floor((x / width) * 8);
      if (block % 2 === 0 && v > 0.35 && v < 0.62) rgb = [[200, 60, 50], [60, 170, 80], [220, 200, 70], [70, 90, 200]][block / 2]!;
      row.set(rgb.map(Math.round), 1 + x * 3);
    }
    rows.push(row);
  }
  const header = Buffer.alloc(13);
  header.writeUInt32BE(width, 0);
  header.writeUInt32BE(height, 4);
  header.set([8, 2, 0, 0, 0], 8); // 8-bit RGB
  const signature = Buffer.from([0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a]);
  return Buffer.concat([signature, chunk('IHDR', header), chunk('IDAT', deflateSync(Buffer.concat(rows))), chunk('IEND', Buffer.alloc(0))]);
}

function scenePosts(p: Page): Request[] {
  const posts: Request[] = [];
  p.on('request', (r) => {
    if (r.method() === 'POST' && new URL(r.url()).pathname === '/api/scenes') posts.push(r);
  });
  return posts;
}

describe('home page', () => {
  it('fills the backend select from the server', async () => {
    const backends = (await (await fetch(`${base}/api/backends`)).json()) as { panorama: { id: string }[]; default: string };
    await page.goto(`${base}/`);
    await page.waitForSelector('#backend[data-state=ready]');
    const options = await page.$$eval('#backend option', (os) => os.map((o) => (o as HTMLOptionElement).value));
    expect(options).toEqual(backends.panorama.map((b) => b.id));
    expect(await page.inputValue('#backend')).toBe(backends.default);
    // a single choice is shown but not offered as a choice
    expect(await page.isDisabled('#backend')).toBe(backends.panorama.length < 2);
  });

  it('shows what the generator understood before anything is built', async () => {
    await page.goto(`${base}/`);
    await page.waitForSelector('#backend[data-state=ready]');
    await page.fill('#prompt', 'a sunny patio with a round table and two chairs');
    await page.waitForSelector('#interpretation[data-scene=terrace]:not([hidden])');
    const text = await page.textContent('#interpretation');
    expect(text).toMatch(/terrace \(outdoors/);
    expect(text).toMatch(/1 table, 2 chairs/);
    expect(text).toMatch(/patio → terrace/);
    expect(text).toMatch(/Added1 house/);
    await page.fill('#prompt', 'an empty salt flat under a clear sky');
    await page.waitForSelector('#interpretation[data-scene=plain]');
    expect(await page.textContent('#interpretation')).toMatch(/none \(an empty place\)/);
  });

  it('creates a scene from a prompt, shows progress and opens the scene', async () => {
    await page.goto(`${base}/`);
    await page.waitForSelector('#backend[data-state=ready]');
    await page.fill('#prompt', 'a beach at sunset with boats');
    await page.selectOption('#quality', 'draft');
    const request = page.waitForRequest((r) => r.method() === 'POST' && r.url().endsWith('/api/scenes'));
    await page.click('#create button[type=submit]');
    // the backend is sent even though the select is disabled (one choice)
    expect((await request).postDataJSON()).toMatchObject({ prompt: 'a beach at sunset with boats', width: 512, backend: 'procedural' });
    await page.waitForSelector('#job:not([hidden]) #job-stage:not(:empty)');
    expect(await page.textContent('#job-stage')).toMatch(/queued|running|done/);
    expect(await page.textContent('#job-elapsed')).toMatch(/^\d+:\d\d$/);
    await page.waitForURL(/\/scenes\/s-[0-9a-f]{12}$/, { timeout: 90_000 });
    // the job wrote a layered bundle: the scene opens in 3D
    await page.waitForSelector('.viewer[data-state=ready]', { timeout: 90_000 });
    const state = await page.evaluate(() => (window as unknown as { strata: { viewer: { state(): { splatsLoaded: number } } } }).strata.viewer.state());
    expect(state.splatsLoaded).toBeGreaterThan(1000);
    expect(await page.textContent('#viewer-title')).toContain('beach');
    await page.goto(`${base}/`);
    await page.waitForSelector('.scenes li[data-status=ready] img');
    const card = page.locator('.scenes li[data-status=ready]', { hasText: 'a beach at sunset with boats' });
    expect(await card.locator('img').getAttribute('src')).toMatch(/\/panorama\.png$/);
    expect(await card.locator('.meta').textContent()).toMatch(/rev 0\b/); // a new scene, not edited yet
    expect(await card.locator('time').getAttribute('datetime')).toMatch(/^\d{4}-\d\d-\d\dT/);
  });

  it('refuses a panorama that is not 2:1, in words, before uploading it', async () => {
    await page.goto(`${base}/`);
    const posts = scenePosts(page);
    await page.setInputFiles('#panorama', { name: 'photo.png', mimeType: 'image/png', buffer: panoramaPng(300, 200) });
    await page.waitForSelector('#upload-check[data-state=bad]');
    const message = (await page.textContent('#upload-check')) ?? '';
    expect(message).toContain('300 × 200');
    expect(message).toMatch(/twice as wide as it is tall \(2:1/);
    await page.click('#create button[type=submit]');
    await page.waitForSelector('#create-error:not([hidden])');
    expect(await page.textContent('#create-error')).toMatch(/^Not uploaded: .*2:1/);
    expect(posts).toHaveLength(0);
    expect(await page.isHidden('#job')).toBe(true);
  });

  it('uploads a 2:1 panorama, shows progress and opens the scene built from it', async () => {
    await page.goto(`${base}/`);
    const posts = scenePosts(page);
    await page.setInputFiles('#panorama', { name: 'courtyard.png', mimeType: 'image/png', buffer: panoramaPng(256, 128) });
    await page.waitForSelector('#upload-check[data-state=ok]');
    expect(await page.isDisabled('#seed')).toBe(true); // seed, quality and generator do not apply to an upload
    await page.fill('#prompt', 'my painted courtyard');
    await page.click('#create button[type=submit]');
    await page.waitForSelector('#job:not([hidden]) #job-stage:not(:empty)');
    await page.waitForURL(/\/scenes\/s-[0-9a-f]{12}$/, { timeout: 90_000 });
    expect(posts).toHaveLength(1);
    expect(posts[0]!.headers()['content-type']).toMatch(/^multipart\/form-data; boundary=/);
    await page.waitForSelector('.viewer[data-state=ready]', { timeout: 90_000 });
    const state = await page.evaluate(() => (window as unknown as { strata: { viewer: { state(): { splatsLoaded: number } } } }).strata.viewer.state());
    expect(state.splatsLoaded).toBeGreaterThan(100);
    expect(await page.textContent('#viewer-title')).toContain('my painted courtyard');
    await page.goto(`${base}/`);
    const card = page.locator('.scenes li[data-status=ready]', { hasText: 'my painted courtyard' });
    await card.locator('img').waitFor();
    expect(await card.textContent()).toContain('uploaded');
  });

  it('counts elapsed time while a job runs, and cancels it', async () => {
    await page.goto(`${base}/`);
    await page.waitForSelector('#backend[data-state=ready]');
    await page.fill('#prompt', 'a long hall of columns');
    await page.selectOption('#quality', 'high');
    await page.click('#create button[type=submit]');
    await page.waitForSelector('#job:not([hidden])');
    await page.waitForSelector('#job-elapsed[data-seconds="1"]', { timeout: 5_000 });
    await page.waitForSelector('#job-elapsed[data-seconds="2"]', { timeout: 5_000 });
    expect(await page.textContent('#job-elapsed')).toBe('0:02');
    expect(await page.textContent('#job-stage')).toMatch(/running · painting the panorama|queued|running/);
    await page.click('#job-cancel');
    await page.waitForSelector('#create-error:not([hidden])', { timeout: 30_000 });
    expect(await page.textContent('#create-error')).toMatch(/^Cancelled after 0:0\d/);
    expect(await page.isHidden('#job')).toBe(true);
  });

  it('shows a failed job in words, with what to change', async () => {
    // the server's own failure event, replayed for a job that took too long (a real one would take minutes)
    const ids = { job_id: 'j-0000000000f1', scene_id: 's-0000000000f1' };
    const failed = { type: 'failed', ...ids, kind: 'generate', status: 'failed', stage: 'panorama', progress: 0.05, error: 'time limit of 600 s exceeded', result: null };
    await page.route('**/api/scenes', (route) =>
      route.request().method() === 'POST' ? route.fulfill({ status: 202, contentType: 'application/json', body: JSON.stringify(ids) }) : route.continue(),
    );
    await page.route(`**/api/jobs/${ids.job_id}/events`, (route) =>
      route.fulfill({ status: 200, contentType: 'text/event-stream', body: `id: 1\nevent: failed\ndata: ${JSON.stringify(failed)}\n\n` }),
    );
    try {
      await page.goto(`${base}/`);
      await page.fill('#prompt', 'a castle');
      await page.click('#create button[type=submit]');
      await page.waitForSelector('#create-error:not([hidden])');
      const text = (await page.textContent('#create-error')) ?? '';
      expect(text).toContain('The scene could not be made: time limit of 600 s exceeded.');
      expect(text).toMatch(/Choose the draft quality/);
      expect(await page.isHidden('#job')).toBe(true);
      expect(await page.isEnabled('#create button[type=submit]')).toBe(true);
    } finally {
      await page.unrouteAll();
    }
  });

  it('says in words when a scene does not exist', async () => {
    await page.goto(`${base}/scenes/s-000000000000`);
    await page.waitForSelector('#viewer-error:not([hidden])');
    expect(await page.textContent('#viewer-error')).toContain('no such scene');
  });
});
