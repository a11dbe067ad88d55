"""Every golden vector decodes to its expected values, and within the quantisation of its source."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import REPO, VECTORS, load_vector, vector_names
from splat_compare import assert_within

from strata.bundle import decode_splats, decode_spz

EXACT = {k: 1e-6 for k in ("positions", "log_scales", "rotations", "colors", "alphas", "sh1", "sh_rest")}


def test_vector_set_is_complete() -> None:
    names = vector_names()
    assert len(names) >= 7
    metas = [load_vector(n)[0] for n in names]
    versions = {m.get("version") for m in metas if m["format"] == "spz"}
    assert {2, 3, 4} <= versions
    assert {m["format"] for m in metas} == {"spz", "ply", "splat"}
    assert {0} < {m["sh_degree"] for m in metas}, "need SH degree 0 and >= 1"
    assert any(m["writer"] != "strata" for m in metas), "one vector must come from an independent writer"


@pytest.mark.parametrize("stem", vector_names())
def test_vector_decodes_as_expected(stem: str) -> None:
    meta, data = load_vector(stem)
    splats = decode_splats(data, meta["file"])
    assert splats.count == meta["count"]
    assert splats.sh_degree == meta["sh_degree"]
    assert splats.antialiased == meta["antialiased"]
    if meta["format"] == "spz":
        info = decode_spz(data)[1]
        assert (info.version, info.fractional_bits) == (meta["version"], meta["fractional_bits"])
    assert_within(splats, meta["expected"], EXACT, f"{stem} vs expected")
    assert_within(splats, meta["source"], meta["tolerance"], f"{stem} vs source")


def test_vectors_regenerate_identically(tmp_path) -> None:
    """make_vectors.py, run now, writes files that decode to the committed expectations."""
    env_path = str(REPO / "shared-formats")
    subprocess.run([sys.executable, str(REPO / "shared-formats" / "make_vectors.py"), "--out", str(tmp_path)],
                   check=True, cwd=env_path, capture_output=True)
    for stem in vector_names():
        committed = json.loads((VECTORS / f"{stem}.json").read_text())
        fresh = json.loads((tmp_path / f"{stem}.json").read_text())
        for key in ("expected", "source"):
            for field, values in committed[key].items():
                np.testing.assert_allclose(fresh[key][field], values, rtol=0, atol=1e-7,
                                           err_msg=f"{stem}.{key}.{field}")
