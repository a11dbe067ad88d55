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
    // the job wrote a layered bundle: the scene opens in 3D
    await page.waitForSelector('.viewer[data-state=ready]', { timeout: 90_000 });
    const state = await page.evaluate(() => (window as unknown as { strata: { viewer: { state(): { splatsLoaded: number } } } }).strata.viewer.state());
    expect(state.splatsLoaded).toBeGreaterThan(1000);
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
