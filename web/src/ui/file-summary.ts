/** What a splat file holds, as a definition list (the inspector and the viewer's file panel). */
import type { SplatData } from '../format/splats';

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

export function summaryFacts(s: SplatData, bytes: number): [string, string][] {
  return [
    ['Splats', s.count.toLocaleString('en')],
    ['SH degree', String(s.shDegree)],
    ['Antialiased', s.antialiased ? 'yes' : 'no'],
    ['File size', `${(bytes / 1024).toFixed(1)} KiB (${s.count ? (bytes / s.count).toFixed(1) : '—'} bytes / splat)`],
    ['Bounds (RUB)', bounds(s)],
  ];
}

export function factList(facts: [string, string][], list: HTMLElement): void {
  list.replaceChildren(
    ...facts.flatMap(([k, v]) => [Object.assign(document.createElement('dt'), { textContent: k }), Object.assign(document.createElement('dd'), { textContent: v })]),
  );
}
