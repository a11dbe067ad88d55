import { execFileSync } from 'node:child_process';
import { join } from 'node:path';
import { describe, expect, it } from 'vitest';
import { REPO } from '../format/test-support';
import { projectGaussian } from './ewa-reference';

const SCRIPT = `
import json, sys
import numpy as np
from strata.backends.procedural.render import Camera
from strata.ops.rasterize_reference import project
rng = np.random.default_rng(4)
n = 200
pos = rng.uniform(-6, 6, (n, 3)); scl = np.exp(rng.uniform(-5, 0, (n, 3))); rot = rng.normal(size=(n, 4))
cam = Camera((0.3, -0.2, 0.5), 25.0, -10.0, 70.0)
w, h = 320, 240
focal = h / 2 / np.tan(np.radians(cam.fov_y) / 2)
vis, mean, cov, z = project(pos, scl, rot, cam.rotation(), np.asarray(cam.position), focal, w, h)
print(json.dumps({"pos": pos.tolist(), "scl": scl.tolist(), "rot": rot.tolist(), "vis": vis.tolist(), "mean": mean.tolist(),
                  "cov": cov.tolist(), "z": z.tolist()}))
`;

describe('EWA projection reference', () => {
  it('agrees with the Python reference rasteriser on 200 random Gaussians', () => {
    const python = process.env.STRATA_PYTHON ?? join(REPO, '.venv', 'bin', 'python');
    const ref = JSON.parse(execFileSync(python, ['-c', SCRIPT], { encoding: 'utf8' }));
    let compared = 0;
    for (let i = 0; i < ref.pos.length; i++) {
      const got = projectGaussian(ref.pos[i], ref.scl[i], ref.rot[i], { position: [0.3, -0.2, 0.5], yaw: 25, pitch: -10, fovY: 70 }, 320, 240);
      expect(got.visible).toBe(ref.vis[i]);
      expect(got.depth).toBeCloseTo(ref.z[i], 9);
      if (!got.visible) continue;
      compared++;
      expect(got.mean[0]).toBeCloseTo(ref.mean[i][0], 6);
      expect(got.mean[1]).toBeCloseTo(ref.mean[i][1], 6);
      const [a, b, c] = got.cov;
      const scale = Math.max(1, Math.abs(ref.cov[i][0][0]), Math.abs(ref.cov[i][1][1]));
      expect(Math.abs(a - ref.cov[i][0][0]) / scale).toBeLessThan(1e-9);
      expect(Math.abs(b - ref.cov[i][0][1]) / scale).toBeLessThan(1e-9);
      expect(Math.abs(c - ref.cov[i][1][1]) / scale).toBeLessThan(1e-9);
    }
    expect(compared).toBeGreaterThan(40);
  });
});
