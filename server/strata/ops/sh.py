"""Real spherical harmonics colour, degrees 0-3, in the 3DGS basis order (SPEC.md section 1)."""

from __future__ import annotations

import numpy as np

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
