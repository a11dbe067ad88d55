/**
 * The viewer page's side panel and overlays: layer / object toggles, the load progress line, the stats
 * line, the renderer path, and a loose file's summary. Each function fills one part of the page
 * mountViewer built.
 */
import type { SplatData } from '../format/splats';
import type { ChosenRenderer, Renderer } from '../render/choose-renderer';
import type { LodStreamer } from '../scene/lod-stream';
import type { Scene, SceneEntry } from '../scene/scene';
import { factList, summaryFacts } from './file-summary';

const $ = <T extends HTMLElement>(root: ParentNode, sel: string) => root.querySelector(sel) as T;
const fmtBytes = (b: number) => (b >= 2 ** 20 ? `${(b / 2 ** 20).toFixed(1)} MiB` : `${(b / 1024).toFixed(1)} KiB`);

/** Say which renderer draws (and why WebGL2, when it was not asked for) in the side panel. */
export function showRendererPath(root: HTMLElement, chosen: ChosenRenderer): void {
  $<HTMLElement>(root, '.viewer').dataset.renderer = chosen.kind;
  const line = Object.assign(document.createElement('p'), { id: 'renderer-path', className: 'hint' });
  line.textContent = chosen.kind === 'webgpu' ? 'Drawn with WebGPU' : `Drawn with WebGL2${chosen.reason ? ` (${chosen.reason})` : ''}`;
  $<HTMLElement>(root, 'aside.panel.side').append(line);
}

function describe(e: SceneEntry): string {
  const range = e.depthRange ? ` · ${e.depthRange[0].toFixed(1)}–${e.depthRange[1].toFixed(1)} m` : '';
  const count = e.expectedSplats || e.splatsLoaded;
  return `${e.name}${range}${count ? ` · ${count.toLocaleString('en')} splats` : ''}`;
}

export function buildToggles(root: HTMLElement, scene: Scene, renderer: Renderer): void {
  for (const kind of ['layer', 'object'] as const) {
    const entries = scene.entries.filter((e) => e.kind === kind);
    const list = $<HTMLUListElement>(root, kind === 'layer' ? '#layers' : '#objects');
    $<HTMLElement>(root, kind === 'layer' ? '#layer-panel' : '#object-panel').hidden = entries.length === 0;
    list.replaceChildren(...entries.map((e) => {
      const li = document.createElement('li');
      li.dataset.id = e.id;
      li.dataset.status = e.status;
      const label = document.createElement('label');
      const box = Object.assign(document.createElement('input'), { type: 'checkbox', checked: e.visible });
      box.addEventListener('change', () => {
        scene.setVisible(e.id, box.checked);
        renderer.requestFrame();
      });
      label.append(box, ` ${describe(e)}`);
      li.append(label);
      return li;
    }));
  }
}

/** The load line: bytes, splats and files so far; each toggle's status. */
export function showProgress(root: HTMLElement, scene: Scene): void {
  const p = scene.progress;
  const bar = $<HTMLProgressElement>(root, '#load-progress');
  bar.max = 1;
  bar.value = p.fraction;
  const bytes = p.bytesTotal ? `${fmtBytes(p.bytesLoaded)} of ${fmtBytes(p.bytesTotal)}` : fmtBytes(p.bytesLoaded);
  const splats = p.splatsExpected ? `${p.splatsLoaded.toLocaleString('en')} of ${p.splatsExpected.toLocaleString('en')} splats` : `${p.splatsLoaded.toLocaleString('en')} splats`;
  $<HTMLElement>(root, '#load-text').textContent = `${bytes} · ${splats} · ${p.filesDone} / ${p.files} files`;
  for (const e of scene.entries) {
    const li = root.querySelector<HTMLElement>(`li[data-id="${CSS.escape(e.id)}"]`);
    if (li) li.dataset.status = e.status;
  }
}

/** The stats overlay, refreshed twice a second; returns its stop function. */
export function startStats(root: HTMLElement, renderer: Renderer, lod: LodStreamer): () => void {
  const stats = $<HTMLElement>(root, '#stats');
  const timer = setInterval(() => {
    const s = renderer.stats;
    const sort = s.sortMs !== null ? ` · sort ${s.sortMs.toFixed(1)} ms` : '';
    const path = renderer.kind === 'webgpu' ? 'WebGPU' : 'WebGL2';
    const budget = lod.active ? ` · levels of detail: ${lod.selected.toLocaleString('en')} under a budget of ${lod.budget.toLocaleString('en')}` : '';
    stats.textContent = `${path} · ${s.fps} fps · ${s.splatsDrawn.toLocaleString('en')} of ${s.splatsLoaded.toLocaleString('en')} splats drawn${sort}${budget}`;
  }, 500);
  return () => clearInterval(timer);
}

export function fillSummary(root: HTMLElement, s: SplatData, bytes: number): void {
  factList(summaryFacts(s, bytes), $<HTMLElement>(root, '#summary-facts'));
  const summary = $<HTMLElement>(root, '#summary');
  summary.dataset.count = String(s.count);
  summary.hidden = false;
}
