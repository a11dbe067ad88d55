/**
 * The editing tests' scenes (fixtures/edit_scene.py): registered in the server's database before it starts,
 * and the Python reference rasteriser's image of a scene folder as it is now (after the server recomposed it).
 */
import { execFileSync } from 'node:child_process';
import { mkdtempSync, readFileSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { REPO } from './paths';
import type { Pose } from './viewer';

const PYTHON = join(REPO, '.venv', 'bin', 'python');
const FIXTURE = join(REPO, 'e2e', 'fixtures', 'edit_scene.py');

export interface EditScenes {
  scenes: { drag: string; conflict: string; sync: string; sync_webgl2: string };
  pose: Pose;
  width: number;
  height: number;
  planes: { id: string; kind: string; normal: [number, number, number]; offset: number }[];
}

export function writeEditScenes(dataDir: string): void {
  execFileSync(PYTHON, [FIXTURE, 'make', dataDir], { stdio: ['ignore', 'ignore', 'inherit'] });
}

export function readEditScenes(dataDir: string): EditScenes {
  return JSON.parse(readFileSync(join(dataDir, 'edit-scenes.json'), 'utf8')) as EditScenes;
}

/** The reference image ([H, W, 3] floats) of the scene's current scene.json (optionally without its contact shadows), and its revision. */
export function renderReference(dataDir: string, sceneId: string, shadows = true): { image: Float32Array; revision: number; seconds: number } {
  const dir = mkdtempSync(join(tmpdir(), 'strata-edit-ref-'));
  try {
    const out = join(dir, 'ref.f32');
    const t0 = performance.now();
    const facts = JSON.parse(execFileSync(PYTHON, [FIXTURE, 'render', join(dataDir, 'scenes', sceneId), out, ...(shadows ? [] : ['--no-shadows'])], { encoding: 'utf8' })) as { revision: number };
    const raw = readFileSync(out);
    return { image: new Float32Array(raw.buffer.slice(raw.byteOffset, raw.byteOffset + raw.byteLength)), revision: facts.revision, seconds: (performance.now() - t0) / 1000 };
  } finally {
    rmSync(dir, { recursive: true, force: true });
  }
}

/** World point -> canvas pixel (the viewer's camera convention: yaw about +Y towards +X, pitch up, RUB). */
export function project(pose: Pose, p: [number, number, number], width: number, height: number): [number, number] {
  const y = (pose.yaw * Math.PI) / 180;
  const t = (pose.pitch * Math.PI) / 180;
  const [cy, sy, cp, sp] = [Math.cos(y), Math.sin(y), Math.cos(t), Math.sin(t)];
  // camera -> world rotation, rows; its columns are right, up, back
  const r = [cy, -sy * sp, -sy * cp, 0, cp, -sp, sy, cy * sp, cy * cp];
  const d = p.map((v, i) => v - pose.position[i]);
  const c = [0, 1, 2].map((k) => r[k] * d[0] + r[3 + k] * d[1] + r[6 + k] * d[2]);
  const f = height / 2 / Math.tan((pose.fovY * Math.PI) / 360);
  return [width / 2 + (f * c[0]) / -c[2], height / 2 - (f * c[1]) / -c[2]];
}
