/** Debian's Chromium driven by playwright-core, with software WebGPU (SwiftShader) enabled. */
import { chromium, type Browser, type BrowserContextOptions, type Page } from 'playwright-core';
import { afterAll, beforeAll } from 'vitest';

export const CHROMIUM_FLAGS = [
  '--headless=new',
  '--no-sandbox',
  '--disable-quic',
  '--no-first-run',
  '--disable-background-networking',
  '--disable-component-update',
  '--disable-sync',
  '--enable-unsafe-webgpu',
  '--enable-features=Vulkan',
  '--use-angle=swiftshader',
  '--use-vulkan=swiftshader',
];

export async function launchChromium(): Promise<Browser> {
  const executablePath = process.env.STRATA_CHROMIUM ?? '/usr/bin/chromium';
  return chromium.launch({ executablePath, args: CHROMIUM_FLAGS, headless: true });
}

/** One browser and page per test file, opened before its tests and closed after them. */
export function usePage(options?: BrowserContextOptions): () => Page {
  let browser: Browser | undefined;
  let page: Page | undefined;
  beforeAll(async () => {
    browser = await launchChromium();
    page = await browser.newPage(options);
  });
  afterAll(async () => browser?.close());
  return () => page!;
}

/** A page in a browser of its own, for tests that need other context options (touch, pixel ratio, init scripts). */
export async function launchPage(options?: BrowserContextOptions): Promise<{ page: Page; close: () => Promise<void> }> {
  const browser = await launchChromium();
  const page = await browser.newPage(options);
  return { page, close: () => browser.close() };
}
