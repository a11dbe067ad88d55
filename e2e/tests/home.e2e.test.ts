/** The home page against the real server: create a scene from a prompt, watch its progress, land on it. */
import type { Page } from 'playwright-core';
import { beforeAll, describe, expect, inject, it } from 'vitest';
import { usePage } from '../src/browser';

const base = inject('baseUrl');
const current = usePage();
let page: Page;

beforeAll(async () => {
  page = current();
});

describe('home page', () => {
  it('creates a scene from a prompt, shows progress and opens the scene', async () => {
    await page.goto(`${base}/`);
    await page.fill('#prompt', 'a beach at sunset with boats');
    await page.selectOption('#quality', 'draft');
    await page.click('#create button[type=submit]');
    await page.waitForSelector('#job:not([hidden]) #job-stage:not(:empty)');
    expect(await page.textContent('#job-stage')).toMatch(/queued|running/);
    await page.waitForURL(/\/scenes\/s-[0-9a-f]{12}$/, { timeout: 90_000 });
    // the 3D view once the pipeline writes a bundle; until then the panorama, with the reason in words
    await page.waitForSelector('#panorama, .viewer[data-state=ready]', { timeout: 60_000 });
    if (await page.$('#panorama')) {
      const size = await page.$eval('#panorama', (img) => new Promise<[number, number]>((resolve) => {
        const i = img as HTMLImageElement;
        if (i.complete) resolve([i.naturalWidth, i.naturalHeight]);
        else i.onload = () => resolve([i.naturalWidth, i.naturalHeight]);
      }));
      expect(size).toEqual([512, 256]);
      expect(await page.textContent('#viewer-error')).toContain('cannot be shown in 3D');
    } else {
      const state = await page.evaluate(() => (window as unknown as { strata: { viewer: { state(): { splatsLoaded: number } } } }).strata.viewer.state());
      expect(state.splatsLoaded).toBeGreaterThan(0);
    }
    expect(await page.textContent('#viewer-title')).toContain('beach');
    await page.goto(`${base}/`);
    await page.waitForSelector('.scenes li[data-status=ready] img');
    expect(await page.textContent('.scenes')).toContain('a beach at sunset with boats');
  });

  it('says in words when a scene does not exist', async () => {
    await page.goto(`${base}/scenes/s-000000000000`);
    await page.waitForSelector('#viewer-error:not([hidden])');
    expect(await page.textContent('#viewer-error')).toContain('no such scene');
  });
});
