"""Real spherical harmonics colour, degrees 0-3, in the 3DGS basis order (SPEC.md section 1).

C0..C3 are the server's one definition of the basis constants; the viewer's table is
web/src/format/sh-basis.ts, its shaders' declarations are generated from that table, and
web/src/render/sh-constants.test.ts fails if either differs from these."""

from __future__ import annotations

import numpy as np

C0 = 0.28209479177387814  # Y_0^0 = 1 / (2 sqrt(pi)); base colour = 0.5 + C0 * f_dc
C1 = 0.4886025119029199
C2 = (1.0925484305920792, -1.0925484305920792, 0.31539156525252005, -1.0925484305920792, 0.5462742152960396)
C3 = (-0.5900435899266435, 2.890611442640554, -0.4570457994644658, 0.3731763325901154, -0.4570457994644658,
      1.445305721320277, -0.5900435899266435)


def sh_basis(d: np.ndarray) -> np.ndarray:  # [N, 3] unit view directions -> [N, 15] basis values (no DC)
    x, y, z = d[:, 0], d[:, 1], d[:, 2]
    xx, yy, zz = x * x, y * y, z * z
    return np.stack([
        -C1 * y, C1 * z, -C1 * x,
        C2[0] * x * y, C2[1] * y * z, C2[2] * (2 * zz - xx - yy), C2[3] * x * z, C2[4] * (xx - yy),
        C3[0] * y * (3 * xx - yy), C3[1] * x * y * z, C3[2] * y * (4 * zz - xx - yy), C3[3] * z * (2 * zz - 3 * xx - 3 * yy),
        C3[4] * x * (4 * zz - xx - yy), C3[5] * z * (xx - yy), C3[6] * x * (xx - 3 * yy),
    ], axis=1)


def eval_sh(colors: np.ndarray,  # [N, 3] base colour 0.5 + C0 f_dc
            sh: np.ndarray | None,  # [N, K, 3] higher coefficients, or None / K = 0
            directions: np.ndarray,  # [N, 3] unit, from the camera towards the Gaussian
            ) -> np.ndarray:  # [N, 3] colour
    if sh is None or sh.shape[1] == 0:
        return colors
    k = sh.shape[1]
    return colors + np.einsum("nk,nkc->nc", sh_basis(directions)[:, :k], sh)


def rotation_matrices(rot: np.ndarray,  # [3, 3] rotation (local -> world)
                      degree: int) -> list[np.ndarray]:
    """Per band l = 1..degree, the (2l+1)x(2l+1) matrix M_l with f_world = M_l f_local: the
    coefficients that give, in world directions d, what the local ones gave at R^T d. Exact for
    band-limited functions, found by least squares over sample directions (no Wigner formulas)."""
    rng = np.random.default_rng(0)
    d = rng.normal(size=(64, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    world = sh_basis(d)  # Y(d)
    local = sh_basis(d @ rot)  # Y(R^T d): rows are (R^T d_i)^T = d_i^T R
    out = []
    start = 0
    for band in range(1, degree + 1):
        size = 2 * band + 1
        yw, yl = world[:, start:start + size], local[:, start:start + size]
        # Y(d) . f_world = Y(R^T d) . f_local for all d, with f_world = M f_local  =>  Y(d) M = Y(R^T d)
        m, *_ = np.linalg.lstsq(yw, yl, rcond=None)
        out.append(m)
        start += size
    return out


def rotate_sh(sh: np.ndarray,  # [N, K, 3] higher coefficients (coefficient-major), K = 3, 8 or 15
              rot: np.ndarray) -> np.ndarray:
    """The SH coefficients of Gaussians rotated by ``rot`` (local -> world), band by band."""
    k = sh.shape[1]
    degree = {0: 0, 3: 1, 8: 2, 15: 3}[k]
    out = np.empty_like(sh)
    start = 0
    for band, m in enumerate(rotation_matrices(np.asarray(rot, np.float64), degree), start=1):
        size = 2 * band + 1
        out[:, start:start + size] = np.einsum("ij,njc->nic", m, sh[:, start:start + size].astype(np.float64))
        start += size
    return out
