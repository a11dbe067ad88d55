"""Rotating SH coefficients with an object: the colour seen from a world direction equals the
local colour seen from the same direction carried into the object's frame."""

from __future__ import annotations

import numpy as np
import pytest

from strata.ops.rasterize_reference import quaternion_to_matrix
from strata.ops.sh import rotate_sh, sh_basis


@pytest.mark.parametrize("k", [3, 8, 15])
def test_rotated_coefficients_reproduce_the_local_colour(k):
    rng = np.random.default_rng(k)
    q = rng.normal(size=4)
    rot = quaternion_to_matrix((q / np.linalg.norm(q))[None])[0]
    local = rng.normal(size=(5, k, 3))
    world = rotate_sh(local, rot)
    d = rng.normal(size=(40, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    y_world = sh_basis(d)[:, :k]
    y_local = sh_basis(d @ rot)[:, :k]  # R^T d
    seen_world = np.einsum("dk,nkc->ndc", y_world, world)
    seen_local = np.einsum("dk,nkc->ndc", y_local, local)
    np.testing.assert_allclose(seen_world, seen_local, atol=1e-9)


def test_identity_rotation_leaves_coefficients_alone():
    sh = np.random.default_rng(0).normal(size=(3, 15, 3))
    np.testing.assert_allclose(rotate_sh(sh, np.eye(3)), sh, atol=1e-12)
