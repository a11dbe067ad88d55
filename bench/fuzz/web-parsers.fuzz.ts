/**
 * The fuzz bench's TypeScript half (`make fuzz`; not in `make test`): the viewer's parsers -- SPZ v2-v4,
 * PLY, .splat, scene.json -- each fed >= FUZZ_RUNS inputs (default 100 k) by fast-check (pinned
 * 4.11.0): byte-level edits of the golden vectors (overwrite, delete, insert, 32-bit words, copied
 * spans; SPZ's gzip payload edited inside and re-wrapped), raw random bytes, and for scene.json
 * structural edits of the example (a random path set to a random JSON value) as well. fast-check is
 * not coverage-guided (no coverage-guided JS fuzzer installs for ESM + TS here: jsfuzz is CommonJS
 * and unmaintained); Python's half runs atheris for that.
 *
 * Every input that throws anything but FormatError is a finding: saved under
 * bench/results/fuzz/findings-web/<parser>/ and counted, and the run goes on. Writes
 * bench/results/fuzz_web.json with the commit, os.cpus().length and the node version read at run time.
 */
import { execFileSync } from 'node:child_process';
import { createHash } from 'node:crypto';
import { existsSync, mkdirSync, readFileSync, readdirSync, renameSync, writeFileSync } from 'node:fs';
import { cpus } from 'node:os';
import { join } from 'node:path';
import { gunzipSync, gzipSync } from 'node:zlib';
import fc from 'fast-check';
import { afterAll, describe, expect, it } from 'vitest';
import { decodeDotSplat } from '../../web/src/format/dot-splat';
import { FormatError } from '../../web/src/format/errors';
import { parseManifest } from '../../web/src/format/manifest';
import { decodePly } from '../../web/src/format/ply';
import { decodeSpz } from '../../web/src/format/spz';
import { REPO, loadVector, vectorStems } from '../../web/src/format/test-support';

const RUNS = Number(process.env.FUZZ_RUNS ?? 100_000);
const SECONDS = Number(process.env.FUZZ_SECONDS ?? 900);
const RESULTS = process.env.FUZZ_OUT ?? join(REPO, 'bench', 'results');
const FINDINGS = join(RESULTS, 'fuzz', 'findings-web');
const REGRESSIONS = join(REPO, 'tests', 'fuzz_vectors');
const COMMIT = commit(); // the code that runs: read at the start, not when the run ends

interface Row { target: string; inputs: number; refused: number; accepted: number; seconds: number; findings: { signature: string; count: number; file: string; message: string }[] }
const rows: Row[] = [];

function seedsOf(format: string): Uint8Array[] {
  return vectorStems().map((s) => loadVector(s)).filter(({ meta }) => meta.format === format).map(({ data }) => data);
}

type Edit = [kind: number, pos: number, value: number, span: Uint8Array];
const editArb = fc.tuple(fc.nat(4), fc.nat(1 << 20), fc.constantFrom(0, 1, 0x7fffffff, 0xffffffff).chain((c) => fc.oneof(fc.constant(c), fc.nat())),
  fc.uint8Array({ minLength: 1, maxLength: 64 }));

function applyEdits(data: Uint8Array, edits: Edit[]): Uint8Array {
  let buf = Array.from(data);
  for (const [kind, p, value, span] of edits) {
    const pos = buf.length ? p % buf.length : 0;
    if (kind === 0 && buf.length) buf[pos] = value & 0xff;
    else if (kind === 1) buf.splice(pos, 1 + (value % 64));
    else if (kind === 2) buf.splice(pos, 0, ...span);
    else if (kind === 3 && buf.length >= 4) {
      const at = Math.min(pos, buf.length - 4);
      for (let i = 0; i < 4; i++) buf[at + i] = (value >>> (i * 8)) & 0xff;
    } else if (buf.length) buf = [...buf.slice(0, pos), ...buf.slice(value % buf.length, (value % buf.length) + span.length), ...buf.slice(pos)];
  }
  return new Uint8Array(buf);
}

/** Seeds edited at the byte level, or raw bytes; an inner (gunzipped) seed is edited and wrapped again. */
function bytesArb(seeds: { data: Uint8Array; inner: boolean }[]): fc.Arbitrary<Uint8Array> {
  const edited = fc.tuple(fc.nat(seeds.length - 1), fc.array(editArb, { minLength: 1, maxLength: 8 })).map(([i, edits]) => {
    const out = applyEdits(seeds[i].data, edits);
    return seeds[i].inner ? new Uint8Array(gzipSync(out)) : out;
  });
  return fc.oneof({ arbitrary: edited, weight: 9 }, { arbitrary: fc.uint8Array({ maxLength: 512 }), weight: 1 });
}

async function fuzz(target: string, arb: fc.Arbitrary<Uint8Array>, decode: (d: Uint8Array) => unknown): Promise<Row> {
  const row: Row = { target, inputs: 0, refused: 0, accepted: 0, seconds: 0, findings: [] };
  const start = performance.now();
  const regressions = join(REGRESSIONS, target);
  const replay = existsSync(regressions) ? readdirSync(regressions).filter((f) => f.endsWith('.bin')).sort() : [];
  const one = async (data: Uint8Array) => {
    row.inputs++;
    try {
      await decode(data);
      row.accepted++;
    } catch (err) {
      if (err instanceof FormatError) { row.refused++; return; }
      const e = err as Error;
      const where = (e.stack ?? '').split('\n').find((l) => l.includes('web/src/')) ?? '';
      const signature = `${e.name ?? typeof err} ${where.replace(/.*web\/src\//, '').replace(/\)$/, '')}`;
      let f = row.findings.find((x) => x.signature === signature);
      if (!f) {
        mkdirSync(join(FINDINGS, target), { recursive: true });
        const file = join(FINDINGS, target, `${createHash('sha1').update(signature).digest('hex').slice(0, 12)}.bin`);
        writeFileSync(file, data);
        f = { signature, count: 0, file, message: String(e.message ?? err).slice(0, 200) };
        row.findings.push(f);
      }
      f.count++;
    }
  };
  for (const name of replay) await one(new Uint8Array(readFileSync(join(regressions, name))));
  const deadline = start + SECONDS * 1000;
  await fc.assert(fc.asyncProperty(arb, async (data) => { if (performance.now() < deadline) await one(data); }),
    { numRuns: RUNS, seed: 22, endOnFailure: true });
  row.seconds = Math.round(performance.now() - start) / 1000;
  rows.push(row);
  return row;
}

const spzSeeds = seedsOf('spz').flatMap((data) => (data[0] === 0x1f && data[1] === 0x8b
  ? [{ data, inner: false }, { data: new Uint8Array(gunzipSync(data)), inner: true }] : [{ data, inner: false }]));
const plain = (format: string) => seedsOf(format).map((data) => ({ data, inner: false }));
const scene = readFileSync(join(REPO, 'shared-formats', 'examples', 'scene.json'));

/** scene.json with one path (picked along its keys and indices) set to a random JSON value. */
const sceneArb: fc.Arbitrary<Uint8Array> = fc.tuple(fc.array(fc.nat(), { minLength: 1, maxLength: 5 }), fc.jsonValue({ maxDepth: 3 }), fc.boolean())
  .map(([path, value, drop]) => {
    const doc = JSON.parse(scene.toString()) as Record<string, unknown>;
    let node: unknown = doc;
    for (let d = 0; d < path.length; d++) {
      if (node === null || typeof node !== 'object') break;
      const keys = Object.keys(node as object);
      if (!keys.length) break;
      const key = keys[path[d] % keys.length];
      const holder = node as Record<string, unknown>;
      if (d === path.length - 1 || holder[key] === null || typeof holder[key] !== 'object') {
        if (drop) delete holder[key];
        else holder[key] = value;
        break;
      }
      node = holder[key];
    }
    return new TextEncoder().encode(JSON.stringify(doc));
  });

function commit(): string {
  try {
    const head = execFileSync('git', ['rev-parse', '--short', 'HEAD'], { cwd: REPO }).toString().trim();
    const dirty = execFileSync('git', ['status', '--porcelain', '--untracked-files=no'], { cwd: REPO }).toString().trim();
    return head + (dirty ? '+dirty' : '');
  } catch { return 'unknown'; }
}

describe('fuzz bench: the viewer parsers raise only FormatError', () => {
  afterAll(() => {
    mkdirSync(RESULTS, { recursive: true });
    const out = { bench: 'fuzz_web', commit: COMMIT, cpus: cpus().length, node: process.version, fast_check: '4.11.0',
      runs_asked: RUNS, seconds_limit: SECONDS, rows };
    writeFileSync(join(RESULTS, '.fuzz_web.json.tmp'), `${JSON.stringify(out, null, 1)}\n`);
    renameSync(join(RESULTS, '.fuzz_web.json.tmp'), join(RESULTS, 'fuzz_web.json'));
  });
  const cases: [string, fc.Arbitrary<Uint8Array>, (d: Uint8Array) => unknown][] = [
    ['spz', bytesArb(spzSeeds), (d) => decodeSpz(d)],
    ['ply', bytesArb(plain('ply')), (d) => decodePly(d)],
    ['splat', bytesArb(plain('splat')), (d) => decodeDotSplat(d)],
    ['scene_json', fc.oneof({ arbitrary: sceneArb, weight: 6 }, { arbitrary: bytesArb([{ data: new Uint8Array(scene), inner: false }]), weight: 4 }),
      (d) => parseManifest(d)],
  ];
  for (const [name, arb, decode] of cases) {
    it(name, async () => {
      const row = await fuzz(name, arb, decode);
      console.log(`${name}: ${row.inputs} inputs, ${row.refused} refused, ${row.findings.length} findings, ${row.seconds} s`);
      expect(row.inputs).toBeGreaterThan(0);
    }, (SECONDS + 120) * 1000);
  }
});
