import { readFileSync } from 'node:fs';
import { join } from 'node:path';
import { describe, expect, it } from 'vitest';
import { FormatError } from './errors';
import { parseManifest, validateManifest } from './manifest';
import { REPO } from './test-support';

const EXAMPLES = join(REPO, 'shared-formats', 'examples');
const example = () => JSON.parse(readFileSync(join(EXAMPLES, 'scene.json'), 'utf8'));
interface Case { path: string; value?: unknown; delete?: boolean; field: string }
const cases = (JSON.parse(readFileSync(join(EXAMPLES, 'invalid-scenes.json'), 'utf8')) as { cases: Case[] }).cases;

function mutate(c: Case): unknown {
  const m = example();
  const keys = c.path.replace(/\[/g, '.').replace(/\]/g, '').split('.');
  let target = m;
  for (const key of keys.slice(0, -1)) target = target[key];
  const last = keys[keys.length - 1];
  if (c.delete) delete target[last];
  else target[last] = c.value;
  return m;
}

describe('scene.json', () => {
  it('accepts the shared example', () => {
    expect(validateManifest(example()).layers.length).toBe(2);
  });

  it.each(cases.map((c) => [`${c.path} -> ${c.field}`, c] as const))('rejects %s naming the same field as Python', (_n, c) => {
    let field = '(accepted)';
    try {
      validateManifest(mutate(c));
    } catch (err) {
      expect(err).toBeInstanceOf(FormatError);
      field = (err as FormatError).field;
    }
    expect(field).toBe(c.field);
  });

  it('rejects garbage, NaN and oversized input', () => {
    expect(() => parseManifest('{not json')).toThrow(/not valid JSON/);
    expect(() => parseManifest(JSON.stringify(example()).replace('38.2', 'NaN'))).toThrow(/not valid JSON/);
    expect(() => parseManifest(' '.repeat(5 * 1024 * 1024))).toThrow(/exceeds/);
  });
});
