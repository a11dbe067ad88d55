/** Helpers for driving the viewer's editor (window.strata.viewer.editing) from the edit and sync tests. */
import type { Page } from 'playwright-core';
import { openViewer } from './viewer';

export type Vec3 = [number, number, number];
export interface Transform { translation: Vec3; rotation: [number, number, number, number]; scale: number }
/** What the editor's state() reports (web/src/edit/edit-controller.ts), as far as the tests read it. */
export interface EditState {
  revision: number;
  pending: number;
  phase: string;
  selected: string | null;
  sync: 'push' | 'poll';
  pushed: number;
  roundTrips: number[];
  serverTimes: number[];
  messages: { kind: string; text: string }[];
  revisions: { revision: number; source: string }[];
  entries: { id: string; kind: string; transform: Transform; visible: boolean; url: string }[];
}
export type Editor = { state(): EditState; setPollInterval(ms: number): void; setPush(on: boolean): void };
declare const window: { strata: { viewer: { editing: Promise<Editor | null> } }; edit: Editor };

/** Open `url` in the viewer and wait for its editor (kept as window.edit). */
export async function openEditor(p: Page, url: string): Promise<EditState> {
  await openViewer(p, url);
  return p.evaluate(async () => {
    const e = await window.strata.viewer.editing;
    if (!e) throw new Error('the page did not start editing');
    window.edit = e;
    return e.state();
  });
}
export const editState = (p: Page) => p.evaluate(() => window.edit.state());
export const waitRevision = (p: Page, rev: number, timeout = 20_000) =>
  p.waitForFunction((r) => window.edit.state().revision >= r && window.edit.state().pending === 0, rev, { timeout });
export const entryOf = (s: EditState, id: string) => s.entries.find((e) => e.id === id)!;

/** Press at `from`, move to `to` in `steps` (CSS pixels = device pixels here), release; a held modifier optional. */
export async function drag(p: Page, from: [number, number], to: [number, number], steps = 6, modifier?: 'Shift'): Promise<void> {
  if (modifier) await p.keyboard.down(modifier);
  await p.mouse.move(from[0], from[1]);
  await p.mouse.down();
  for (let k = 1; k <= steps; k++) await p.mouse.move(from[0] + ((to[0] - from[0]) * k) / steps, from[1] + ((to[1] - from[1]) * k) / steps);
  await p.mouse.up();
  if (modifier) await p.keyboard.up(modifier);
}
