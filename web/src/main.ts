/**
 * The page: "/" is the home (new scene, scenes) plus the splat-file inspector (a local file, decoded in
 * the worker); "/?url=<file>" and "/scenes/<id>" open the 3D viewer.
 */
import { LoadError, SplatLoader, type LoadProgress } from './format/splat-loader';
import type { SplatData } from './format/splats';
import { checkGpuCompaction } from './render/compact/compact-check';
import { checkGpuSort } from './render/sort/radix-sort-check';
import { explain } from './ui/explain';
import { factList, summaryFacts } from './ui/file-summary';
import { mountHome } from './ui/home';
import { mountViewer, type ViewerHandle } from './ui/viewer-page';

const loader = new SplatLoader();
const $ = <T extends HTMLElement>(id: string) => document.getElementById(id) as T;

function showProgress(p: LoadProgress | null): void {
  const bar = $<HTMLProgressElement>('progress');
  const text = $('progress-text');
  bar.hidden = text.hidden = p === null;
  if (p === null) return;
  bar.max = p.total || 1;
  bar.value = p.total ? p.loaded : 0;
  text.textContent = `${(p.loaded / 1024).toFixed(1)} KiB${p.total ? ` of ${(p.total / 1024).toFixed(1)} KiB` : ''}`;
}

function showError(err: unknown): void {
  const box = $('error');
  const { title, detail } = explain(err);
  box.replaceChildren(Object.assign(document.createElement('h2'), { textContent: title }), Object.assign(document.createElement('p'), { textContent: detail }));
  box.hidden = false;
  $('summary').hidden = true;
}

function showSummary(name: string, s: SplatData, bytes: number): void {
  $('error').hidden = true;
  $('summary-name').textContent = name;
  factList(summaryFacts(s, bytes), $('summary-facts'));
  const summary = $('summary');
  summary.dataset.count = String(s.count);
  summary.hidden = false;
}

$('open-url').addEventListener('submit', (event) => {
  event.preventDefault();
  const url = $<HTMLInputElement>('url').value.trim();
  if (url) location.assign(`/?url=${encodeURIComponent(url)}`);
});

$<HTMLInputElement>('file').addEventListener('change', async (event) => {
  const file = (event.target as HTMLInputElement).files?.[0];
  if (!file) return;
  showProgress({ loaded: 0, total: file.size });
  try {
    const { splats, bytes } = await loader.loadBytes(file.name, await file.arrayBuffer());
    showSummary(file.name, splats, bytes);
  } catch (err) {
    showError(err instanceof LoadError || err instanceof Error ? err : new Error(String(err)));
  } finally {
    showProgress(null);
  }
});

// For the browser tests and the console: the decode worker, the viewer, and the GPU sort / compaction checks.
const strata: {
  loader: SplatLoader; viewer: ViewerHandle | null; viewerReady: Promise<ViewerHandle | null>;
  sortCheck: (n: number, seed?: number) => ReturnType<typeof checkGpuSort>; compactCheck: (files: number, seed?: number) => ReturnType<typeof checkGpuCompaction>;
} = {
  loader,
  viewer: null,
  viewerReady: Promise.resolve(null),
  sortCheck: async (n, seed = 1) => {
    const adapter = await navigator.gpu?.requestAdapter();
    if (!adapter) throw new Error('no WebGPU adapter');
    const device = await adapter.requestDevice({ label: 'sort-check' });
    try {
      return await checkGpuSort(device, n, seed);
    } finally {
      device.destroy();
    }
  },
  compactCheck: async (files, seed = 1) => {
    const adapter = await navigator.gpu?.requestAdapter();
    if (!adapter) throw new Error('no WebGPU adapter');
    const device = await adapter.requestDevice({ label: 'compact-check' });
    try {
      return await checkGpuCompaction(device, files, seed);
    } finally {
      device.destroy();
    }
  },
};
Object.assign(window, { strata });

const sceneMatch = /^\/scenes\/([a-z0-9][a-z0-9_-]{0,63})\/?$/.exec(location.pathname);
const fileUrl = new URLSearchParams(location.search).get('url');
if (sceneMatch || fileUrl) {
  document.querySelector('header')?.remove();
  $('inspector').remove();
  strata.viewerReady = mountViewer($('home'), sceneMatch ? { kind: 'scene', id: sceneMatch[1] } : { kind: 'url', url: fileUrl! }, loader).then((v) => (strata.viewer = v));
} else {
  mountHome($('home'));
}
