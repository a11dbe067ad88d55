"""scene.json ``walkable``: the walkable grid's encoding (SPEC.md "scene.json") and the rules a schema cannot state.

Cells are bit-packed row-major (bit j * nx + i is cell column i, row j; the most significant bit of each
byte first; the last byte zero-padded), then base64. Row j spans z0 + [j, j + 1) * cell, column i spans
x0 + [i, i + 1) * cell, on the floor plane y = plane_y = -camera_height.
"""

from __future__ import annotations

import base64
import binascii
import math

import numpy as np

from .errors import BundleFormatError

PLANE_TOLERANCE = 1e-3  # |plane_y + camera_height| allowed, metres


def pack_cells(cells: np.ndarray) -> str:  # [nz, nx] bool -> base64 text
    return base64.b64encode(np.packbits(np.asarray(cells, bool).ravel()).tobytes()).decode("ascii")


def unpack_cells(text: str, nx: int, nz: int) -> np.ndarray:  # -> [nz, nx] bool; BundleFormatError naming walkable.cells
    try:
        raw = base64.b64decode(text.encode("ascii"), validate=True)
    except (binascii.Error, UnicodeEncodeError) as exc:
        raise BundleFormatError("scene.json", "walkable.cells", f"not base64 ({exc})") from None
    expected = (nx * nz + 7) // 8
    if len(raw) != expected:
        raise BundleFormatError("scene.json", "walkable.cells", f"{len(raw)} bytes, expected {expected} for a {nx} x {nz} grid")
    return np.unpackbits(np.frombuffer(raw, np.uint8), count=nx * nz).astype(bool).reshape(nz, nx)


def check_walkable(walkable: dict) -> np.ndarray:
    """The rules beyond the schema (SPEC.md): the cells decode to the grid's size, the plane is the floor below
    the capture camera, and the capture point's cell is walkable (a person stands there). -> the [nz, nx] grid."""
    nx, nz = walkable["size"]
    cells = unpack_cells(walkable["cells"], nx, nz)
    gap = abs(walkable["plane_y"] + walkable["camera_height"])
    if gap > PLANE_TOLERANCE:
        raise BundleFormatError("scene.json", "walkable.plane_y", f"{walkable['plane_y']} is not -camera_height ({walkable['camera_height']})")
    cell = walkable["cell"]
    i = math.floor(-walkable["origin"][0] / cell)
    j = math.floor(-walkable["origin"][1] / cell)
    if not (0 <= i < nx and 0 <= j < nz):
        raise BundleFormatError("scene.json", "walkable.origin", "the grid does not contain the capture point (x = 0, z = 0)")
    if not cells[j, i]:
        raise BundleFormatError("scene.json", "walkable.cells", f"the capture point's cell ({i}, {j}) is not walkable")
    return cells


def region_to_json(region) -> dict:
    """A ``strata.ops.walkable.WalkableRegion`` -> the scene.json ``walkable`` object."""
    nz, nx = region.cells.shape
    out = {"plane_y": round(float(region.plane_y), 6), "cell": float(region.cell),
           "origin": [float(region.origin[0]), float(region.origin[1])], "size": [int(nx), int(nz)],
           "cells": pack_cells(region.cells), "outline": region.outline, "area_m2": round(region.area_m2, 4),
           "camera_height": round(float(region.camera_height), 6), "source": "estimated"}
    if region.note:
        out["note"] = region.note
    return out


def region_from_json(walkable: dict):
    """The scene.json ``walkable`` object -> a ``strata.ops.walkable.WalkableRegion`` (checked)."""
    from ..ops.walkable import WalkableRegion  # the numerics stay out of the format's import

    cells = check_walkable(walkable)
    return WalkableRegion(float(walkable["plane_y"]), float(walkable["cell"]),
                          (float(walkable["origin"][0]), float(walkable["origin"][1])), cells,
                          walkable.get("outline", []), float(walkable["camera_height"]), walkable.get("note"))
