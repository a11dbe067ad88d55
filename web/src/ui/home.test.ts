import { describe, expect, it } from 'vitest';
import { DEFAULT_UPLOAD, describeInterpretation, failureAdvice, plural, formatElapsed, panoramaProblem, sniffImage, stageLabel } from './home';

const png = (width: number, height: number, bytes = 1000) => ({ name: 'p.png', bytes, format: 'image/png', width, height });

describe('home page helpers', () => {
  it('accepts a 2:1 PNG or JPEG within the limits', () => {
    expect(panoramaProblem(png(256, 128))).toBeNull();
    expect(panoramaProblem({ ...png(8192, 4096), format: 'image/jpeg' })).toBeNull();
  });

  it('refuses what the server would refuse, saying what to change', () => {
    expect(panoramaProblem(png(300, 200))).toMatch(/300 × 200 px.*twice as wide as it is tall.*2:1.*300 × 150/);
    // a pixel off 2:1 (as some exporters write) is taken: the server resamples it with a note
    expect(panoramaProblem(png(1181, 591))).toBeNull();
    expect(panoramaProblem(png(1181, 591), { ...DEFAULT_UPLOAD, aspect_tolerance: 0 })).toMatch(/1181 × 591 px/);
    expect(panoramaProblem(png(128, 64))).toMatch(/at least 256 × 128/);
    expect(panoramaProblem(png(16384, 8192))).toMatch(/at most 8192 × 4096/);
    expect(panoramaProblem({ ...png(256, 128), format: null })).toMatch(/not a PNG or JPEG/);
    expect(panoramaProblem(png(256, 128, 65 * 2 ** 20))).toMatch(/65 MiB.*at most 64 MiB/);
    expect(panoramaProblem({ ...png(256, 128), width: null, height: null })).toMatch(/could not be read/);
  });

  it('sniffs PNG and JPEG signatures', () => {
    expect(sniffImage(new Uint8Array([0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a]))).toBe('image/png');
    expect(sniffImage(new Uint8Array([0xff, 0xd8, 0xff, 0xe0]))).toBe('image/jpeg');
    expect(sniffImage(new TextEncoder().encode('GIF89a'))).toBeNull();
  });

  it('formats elapsed time and names stages', () => {
    expect([formatElapsed(0), formatElapsed(7.9), formatElapsed(65), formatElapsed(3725)]).toEqual(['0:00', '0:07', '1:05', '1:02:05']);
    expect(stageLabel('lift')).toBe('turning layers into Gaussians');
    expect(stageLabel('capture')).toBe('matching the panorama');
    expect(stageLabel('new_stage')).toBe('new stage');
  });

  it('turns server errors into what to change', () => {
    expect(failureAdvice('time limit of 600 s exceeded', 'generate')).toMatch(/600 s.*draft quality/);
    expect(failureAdvice('the worker process exited with code -9', 'generate')).toMatch(/memory/);
    expect(failureAdvice('ValueError: bad', 'import')).toMatch(/2:1/);
    expect(failureAdvice(null, 'generate')).toMatch(/seed/);
  });
});

describe('the interpretation of a prompt', () => {
  const base = { indoor: false, excluded: [], empty: false, mapped: [], not_buildable: [], ignored: [], notes: [] };
  it('shows the scene, the objects with counts, what was added and how words were read', () => {
    const lines = describeInterpretation({
      ...base,
      scene_type: 'terrace',
      scene_from: "'patio'",
      objects: [{ kind: 'table', count: 1 }, { kind: 'chair', count: 2 }],
      mapped: [{ word: 'patio', to: 'terrace', via: ['patio'], source: 'wordnet' }, { word: 'round table', to: 'table', via: ['round table', 'table'], source: 'wordnet' }, { word: 'veranda', to: 'terrace', via: ['veranda', 'porch'], source: 'wordnet' }],
      added: [{ kind: 'house', count: 1 }],
      added_why: 'a terrace adjoins a house',
      built: [{ kind: 'table', count: 1 }, { kind: 'chair', count: 1 }, { kind: 'house', count: 1 }],
      ignored: ['glorbnax'],
    });
    const text = Object.fromEntries(lines.map((l) => [l.label, l.text]));
    expect(text['Scene']).toBe("terrace (outdoors; from 'patio')");
    expect(text['Objects']).toBe('1 table, 2 chairs');
    expect(text['Added']).toBe('1 house (a terrace adjoins a house)');
    expect(text['No room for']).toBe('chair');
    expect(text['Read as']).toBe('patio → terrace; round table → table; veranda → terrace (veranda → porch)');
    expect(text['Ignored']).toBe('glorbnax');
  });

  it('writes counts as a person would', () => {
    expect([plural(1, 'coffee_table'), plural(2, 'bench'), plural(3, 'cactus'), plural(2, 'street_lamp'), plural(4, 'shelf')]).toEqual(['1 coffee table', '2 benches', '3 cacti', '2 street lamps', '4 shelves']);
  });

  it('says an empty place stays empty, and names what cannot be built', () => {
    const lines = describeInterpretation({
      ...base,
      scene_type: 'living_room',
      indoor: true,
      scene_from: 'no place word: the default',
      objects: [],
      empty: true,
      excluded: ['coffee_table'],
      not_buildable: [{ words: 'spaceship bridge', what: 'a structure', negated: false }, { words: 'people', what: 'a person', negated: true }],
      added: [],
      built: [],
      nonsense: true,
    });
    const text = Object.fromEntries(lines.map((l) => [l.label, l.text]));
    expect(text['Objects']).toBe('none (an empty place)');
    expect(text['Added']).toBe('nothing: the prompt says empty');
    expect(text['Left out']).toBe('coffee table');
    expect(text['Cannot build']).toBe('spaceship bridge (a structure)');
    expect(text['Note']).toMatch(/no word was understood/);
  });
});
