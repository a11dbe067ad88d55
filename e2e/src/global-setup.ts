/**
 * Starts the real Strata server (the README's run path, on a free port and a
 * temporary data folder holding the golden vectors as a scene) for all e2e tests.
 */
import { execFileSync, spawn, type ChildProcess } from 'node:child_process';
import { cpSync, existsSync, mkdirSync, mkdtempSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import { createServer } from 'node:net';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import type { TestProject } from 'vitest/node';
import { writeEditScenes } from './edit-scenes';
import { REPO } from './paths';

async function freePort(): Promise<number> {
  return new Promise((resolve, reject) => {
    const srv = createServer();
    srv.once('error', reject);
    srv.listen(0, '127.0.0.1', () => {
      const port = (srv.address() as { port: number }).port;
      srv.close(() => resolve(port));
    });
  });
}

async function waitForHealth(base: string, child: ChildProcess, log: () => string): Promise<void> {
  const deadline = Date.now() + 60_000;
  while (Date.now() < deadline) {
    if (child.exitCode !== null) throw new Error(`strata serve exited with ${child.exitCode}:\n${log()}`);
    try {
      const res = await fetch(`${base}/api/health`);
      if (res.ok) return;
    } catch {
      // not listening yet
    }
    await new Promise((r) => setTimeout(r, 200));
  }
  throw new Error(`strata serve did not answer /api/health within 60 s:\n${log()}`);
}

/**
 * The viewer's test scenes: the reference bundle and its Python reference image (fixtures/reference_scene.py),
 * a copy missing one layer file, a bundle whose scene.json breaks the schema, and one with levels of detail.
 */
function writeViewerScenes(dir: string): void {
  const python = join(REPO, '.venv', 'bin', 'python');
  execFileSync(python, [join(REPO, 'e2e', 'fixtures', 'reference_scene.py'), dir, 'viewer-ref'], { stdio: ['ignore', 'ignore', 'inherit'] });
  // levels of detail: ~20k Gaussians in three layers, levels from 1,000 Gaussians a file (fixtures/lod_scene.py)
  execFileSync(python, [join(REPO, 'e2e', 'fixtures', 'lod_scene.py'), dir, 'viewer-lod', '20000', '1000'], { stdio: ['ignore', 'ignore', 'inherit'] });
  const missing = join(dir, 'scenes', 'viewer-missing');
  cpSync(join(dir, 'scenes', 'viewer-ref'), missing, { recursive: true });
  rmSync(join(missing, 'layers', 'layer-1.spz'));
  const bad = join(dir, 'scenes', 'viewer-bad');
  mkdirSync(bad, { recursive: true });
  const manifest = JSON.parse(readFileSync(join(dir, 'scenes', 'viewer-ref', 'scene.json'), 'utf8'));
  writeFileSync(join(bad, 'scene.json'), JSON.stringify({ ...manifest, scene_id: 'viewer-bad', layers: 'none' }));
}

let child: ChildProcess | null = null;
let dataDir = '';

export async function setup(project: TestProject): Promise<void> {
  const strata = join(REPO, '.venv', 'bin', 'strata');
  if (!existsSync(strata)) throw new Error(`${strata} is missing: run the README's test command (make test)`);
  if (!existsSync(join(REPO, 'web', 'dist', 'index.html'))) throw new Error('web/dist is not built: run `npm run build`');
  dataDir = mkdtempSync(join(tmpdir(), 'strata-e2e-'));
  const scene = join(dataDir, 'scenes', 'vectors');
  mkdirSync(scene, { recursive: true });
  cpSync(join(REPO, 'shared-formats', 'vectors'), scene, { recursive: true });
  writeViewerScenes(dataDir);
  writeEditScenes(dataDir); // registered in the database before the server opens it
  const port = await freePort();
  let output = '';
  child = spawn(strata, ['serve', '--port', String(port), '--data-dir', dataDir], { stdio: ['ignore', 'pipe', 'pipe'] });
  child.stdout!.on('data', (d) => (output += d));
  child.stderr!.on('data', (d) => (output += d));
  const base = `http://127.0.0.1:${port}`;
  await waitForHealth(base, child, () => output);
  project.provide('baseUrl', base);
  project.provide('dataDir', dataDir);
}

export async function teardown(): Promise<void> {
  child?.kill('SIGTERM');
  if (dataDir) rmSync(dataDir, { recursive: true, force: true });
}

declare module 'vitest' {
  export interface ProvidedContext {
    baseUrl: string;
    dataDir: string;
  }
}
