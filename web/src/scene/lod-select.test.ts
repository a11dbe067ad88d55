import { describe, expect, it } from 'vitest';
import { deviceClass, selectLevels, splatBudget, type LodItem } from './lod-select';

const item = (distance: number, visible = true): LodItem => ({ counts: [80_000, 10_000, 1_200], sizes: [0.01, 0.03, 0.09], distance, visible });

describe('selectLevels', () => {
  it('draws everything at its finest when the budget allows', () => {
    const { levels, splats } = selectLevels([item(1), item(5)], 1e9, 500);
    expect(levels).toEqual([0, 0]);
    expect(splats).toBe(160_000);
  });

  it('keeps within the budget and refines the nearer item first', () => {
    const { levels, splats } = selectLevels([item(8), item(1)], 95_000, 500);
    expect(splats).toBeLessThanOrEqual(95_000);
    expect(levels).toEqual([1, 0]);
  });

  it('never goes below the coarsest levels, and hidden items cost nothing', () => {
    expect(selectLevels([item(1), item(2)], 10, 500)).toEqual({ levels: [2, 2], splats: 2_400 });
    const { levels, splats } = selectLevels([item(1, false), item(2)], 81_200, 500);
    expect(levels).toEqual([2, 0]);
    expect(splats).toBe(80_000);
  });

  it('draws no fewer Gaussians with a larger budget', () => {
    const items = [item(0.5), item(3), item(12), { counts: [4000], sizes: [0.02], distance: 2, visible: true }];
    let last = 0;
    for (const budget of [0, 5_000, 20_000, 90_000, 150_000, 300_000]) {
      const { splats } = selectLevels(items, budget, 800);
      expect(splats).toBeGreaterThanOrEqual(last);
      last = splats;
    }
    expect(last).toBe(244_000);
  });
});

describe('the budget', () => {
  it('comes from ?budget= or the device class', () => {
    expect(splatBudget('?budget=250000', 'desktop')).toBe(250_000);
    expect(splatBudget('', 'headset')).toBe(1_000_000);
    expect(splatBudget('?x=1', 'desktop')).toBe(3_000_000);
    expect(() => splatBudget('?budget=lots', 'desktop')).toThrow(/budget=lots/);
  });

  it('is a headset budget where immersive VR is offered', async () => {
    const vr = { isSessionSupported: async (mode: string) => mode === 'immersive-vr' };
    expect(await deviceClass({ userAgent: 'Mozilla/5.0 (X11; Linux x86_64)', xr: vr })).toBe('headset');
    expect(await deviceClass({ userAgent: 'Mozilla/5.0 (X11; Linux x86_64)' })).toBe('desktop');
    expect(await deviceClass({ userAgent: 'Mozilla/5.0 (Linux; Android 12; Quest 3) OculusBrowser/35.0' })).toBe('headset');
  });
});
