"""The height field of outdoor ground, one definition for placement (Python) and the ray caster (numba)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit


RELIEF_FADE = 400.0  # metres: the relief starts fading out here ...
RELIEF_END = 500.0  # ... and is gone here


class TerrainParams(NamedTuple):
    amplitude: float  # metres of relief far from the camera
    wavelength: float  # metres per noise cycle
    flat_radius: float  # relief ramps in from here to 3x here (the camera stands on flat ground)
    slope_x: float  # a tilt of the whole ground (beaches slope into the water)
    slope_z: float


# lattice values of the value noise: a fixed 256 x 256 table (period 256 cells, kilometres for
# any wavelength used here), looked up instead of hashed in the ray caster's inner loop
_LATTICE = np.random.default_rng(20261213).random((256, 256))


@njit(cache=True, error_model="numpy")
def value_noise2(x: float, z: float, seed: int) -> float:
    ix, iz = int(np.floor(x)), int(np.floor(z))
    fx, fz = x - ix, z - iz
    ux, uz = fx * fx * (3 - 2 * fx), fz * fz * (3 - 2 * fz)
    ix0, iz0 = (ix + 37 * seed) & 255, (iz + 91 * seed) & 255
    ix1, iz1 = (ix0 + 1) & 255, (iz0 + 1) & 255
    a, b = _LATTICE[iz0, ix0], _LATTICE[iz0, ix1]
    c, d = _LATTICE[iz1, ix0], _LATTICE[iz1, ix1]
    return (a + (b - a) * ux) * (1 - uz) + (c + (d - c) * ux) * uz


@njit(cache=True, error_model="numpy")
def height(x: float, z: float, amplitude: float, wavelength: float, flat_radius: float, slope_x: float, slope_z: float) -> float:
    """Ground height (relative to the ground plane through the camera's feet) at (x, z)."""
    h = slope_x * x + slope_z * z
    if amplitude <= 0.0:
        return h
    r = np.sqrt(x * x + z * z)
    t = min(max((r - flat_radius) / (2.0 * flat_radius + 1e-9), 0.0), 1.0)
    ramp = t * t * (3 - 2 * t)
    n, f, a = 0.0, 1.0 / wavelength, 1.0
    for octave in range(4):
        n += a * (value_noise2(x * f, z * f, 17 + octave) - 0.5)
        f *= 2.0
        a *= 0.5
    # past RELIEF_END metres from the world origin the ground is exactly its tilted base plane (far
    # relief comes from the mountain primitives), so the ray caster marches a bounded disc only
    f = min(max((r - RELIEF_FADE) / (RELIEF_END - RELIEF_FADE), 0.0), 1.0)
    return h + amplitude * (0.35 * ramp + ramp * n + 0.15 * n) * (1.0 - f * f * (3 - 2 * f))


def terrain_height(x: float, z: float, p: TerrainParams) -> float:
    return float(height(float(x), float(z), *map(float, p)))
