/**
 * Which level of detail each layer / object draws (SPEC.md 6.2): every item starts at its coarsest level,
 * then the item whose current level looks largest on screen (median splat size x focal / distance, in
 * pixels) is refined one level at a time while the Gaussians drawn stay within the budget. An item that
 * cannot refine within the budget stops there; the others go on. Hidden items cost nothing.
 */

export interface LodItem {
  /** Gaussians of level k (k = 0 the finest; decreasing) */
  counts: readonly number[];
  /** level k's median largest standard deviation, world metres */
  sizes: readonly number[];
  /** metres from the camera (already clamped away from 0) */
  distance: number;
  visible: boolean;
}

/** Headsets: Spark's guidance for Meta Quest 3 at 72 fps; desktops: three times that (issue #21). */
export const BUDGET_BY_DEVICE = { headset: 1_000_000, desktop: 3_000_000 } as const;
export type DeviceClass = keyof typeof BUDGET_BY_DEVICE;

/** The level index chosen per item, and the Gaussians they draw. */
export function selectLevels(items: readonly LodItem[], budget: number, focalPx: number): { levels: number[]; splats: number } {
  const levels = items.map((it) => it.counts.length - 1);
  let used = items.reduce((s, it, i) => s + (it.visible ? it.counts[levels[i]] : 0), 0);
  const stuck = items.map((it) => !it.visible);
  for (;;) {
    let best = -1;
    let bestPx = -Infinity;
    items.forEach((it, i) => {
      if (stuck[i] || levels[i] === 0) return;
      const px = (it.sizes[levels[i]] * focalPx) / it.distance;
      if (px > bestPx) {
        bestPx = px;
        best = i;
      }
    });
    if (best < 0) break;
    const it = items[best];
    const cost = it.counts[levels[best] - 1] - it.counts[levels[best]];
    if (used + cost > budget) {
      stuck[best] = true;
      continue;
    }
    used += cost;
    levels[best]--;
  }
  return { levels, splats: used };
}

/** `?budget=N` when given (a whole number >= 1), else the device class's default. */
export function splatBudget(search: string, device: DeviceClass): number {
  const raw = new URLSearchParams(search).get('budget');
  if (raw === null) return BUDGET_BY_DEVICE[device];
  const n = Number(raw);
  if (!Number.isInteger(n) || n < 1) throw new Error(`budget=${raw} is not a splat count: use a whole number of at least 1`);
  return n;
}

/** A headset browser (immersive VR offered, or a headset's user agent) or a desktop one. */
export async function deviceClass(nav: Pick<Navigator, 'userAgent'> & { xr?: { isSessionSupported(mode: string): Promise<boolean> } } = navigator): Promise<DeviceClass> {
  if (/OculusBrowser|Quest|Pico|Wolvic|VisionOS/i.test(nav.userAgent)) return 'headset';
  const vr = nav.xr ? await nav.xr.isSessionSupported('immersive-vr').catch(() => false) : false;
  return vr ? 'headset' : 'desktop';
}
