/**
 * The page: "/" is the home (new scene, scenes) plus the splat-file inspector (?url=… or a local
 * file, decoded in the worker); "/scenes/<id>" shows one scene.
 */
import { LoadError, SplatLoader, type LoadProgress } from './format/splat-loader';
import type { SplatData } from './format/splats';
import { mountHome, mountScene } from './ui/home';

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

function explain(err: unknown): { title: string; detail: string } {
  if (err instanceof LoadError && err.kind === 'network') return { title: 'The file could not be downloaded', detail: err.message };
  if (err instanceof LoadError && err.kind === 'format') {
    return { title: 'This is not a splat file Strata can read', detail: `${err.message}. Supported: SPZ (versions 2–4), 3DGS PLY (binary), .splat.` };
  }
  return { title: 'Something went wrong', detail: String((err as Error)?.message ?? err) };
}

function showError(err: unknown): void {
  const box = $('error');
  const { title, detail } = explain(err);
  box.replaceChildren(Object.assign(document.createElement('h2'), { textContent: title }), Object.assign(document.createElement('p'), { textContent: detail }));
  box.hidden = false;
  $('summary').hidden = true;
}

function bounds(s: SplatData): string {
  if (s.count === 0) return '—';
  const lo = [Infinity, Infinity, Infinity];
  const hi = [-Infinity, -Infinity, -Infinity];
  for (let i = 0; i < s.count * 3; i++) {
    lo[i % 3] = Math.min(lo[i % 3], s.positions[i]);
    hi[i % 3] = Math.max(hi[i % 3], s.positions[i]);
  }
  const f = (v: number[]) => `(${v.map((x) => x.toFixed(2)).join(', ')})`;
  return `${f(lo)} → ${f(hi)} m`;
}

function showSummary(name: string, s: SplatData, bytes: number): void {
  $('error').hidden = true;
  $('summary-name').textContent = name;
  const facts: [string, string][] = [
    ['Splats', s.count.toLocaleString('en')],
    ['SH degree', String(s.shDegree)],
    ['Antialiased', s.antialiased ? 'yes' : 'no'],
    ['File size', `${(bytes / 1024).toFixed(1)} KiB (${s.count ? (bytes / s.count).toFixed(1) : '—'} bytes / splat)`],
    ['Bounds (RUB)', bounds(s)],
  ];
  $('summary-facts').replaceChildren(
    ...facts.flatMap(([k, v]) => [Object.assign(document.createElement('dt'), { textContent: k }), Object.assign(document.createElement('dd'), { textContent: v })]),
  );
  const summary = $('summary');
  summary.dataset.count = String(s.count);
  summary.hidden = false;
}

async function openUrl(url: string): Promise<void> {
  showProgress({ loaded: 0, total: 0 });
  try {
    const { splats, bytes } = await loader.loadUrl(url, showProgress);
    showSummary(url, splats, bytes);
  } catch (err) {
    showError(err);
  } finally {
    showProgress(null);
  }
}

$('open-url').addEventListener('submit', (event) => {
  event.preventDefault();
  const url = $<HTMLInputElement>('url').value.trim();
  if (!url) return;
  history.replaceState(null, '', `?url=${encodeURIComponent(url)}`);
  void openUrl(url);
});

$<HTMLInputElement>('file').addEventListener('change', async (event) => {
  const file = (event.target as HTMLInputElement).files?.[0];
  if (!file) return;
  try {
    const { splats, bytes } = await loader.loadBytes(file.name, await file.arrayBuffer());
    showSummary(file.name, splats, bytes);
  } catch (err) {
    showError(err);
  }
});

const sceneMatch = /^\/scenes\/([a-z0-9][a-z0-9_-]{0,63})\/?$/.exec(location.pathname);
if (sceneMatch) {
  $('inspector').hidden = true;
  void mountScene($('home'), sceneMatch[1]);
} else {
  mountHome($('home'));
}

const initial = new URLSearchParams(location.search).get('url');
if (initial) {
  $<HTMLInputElement>('url').value = initial;
  void openUrl(initial);
}

// For the browser tests and the console: decode through the same worker the page uses.
Object.assign(window, { strata: { loader } });
