"""Every input the fuzz bench (bench/fuzz, ``make fuzz``) found crashing a parser, replayed: each must now be
refused with the parser's own error (or accepted), never raise anything else. The vectors live in
tests/fuzz_vectors/<parser>/; the parsers and their refusal types are bench/fuzz/targets.py's."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench" / "fuzz"))
from targets import REGRESSIONS, load_targets  # noqa: E402

VECTORS = sorted(REGRESSIONS.glob("*/*.bin"))


@pytest.fixture(scope="module")
def targets():
    return load_targets()


def test_every_vector_names_a_parser(targets):
    assert VECTORS, "tests/fuzz_vectors holds no findings"
    assert {p.parent.name for p in VECTORS} <= set(targets)


@pytest.mark.parametrize("path", VECTORS, ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_finding_is_refused_cleanly(targets, path: Path):
    target = targets[path.parent.name]
    try:
        target.call(path.read_bytes())
    except target.refusals as exc:
        assert getattr(exc, "field", None), f"{type(exc).__name__} names no field: {exc}"


def test_the_seeds_are_accepted(targets):
    """The fuzz seeds are valid inputs: a parser that refused them would make every finding vacuous."""
    for target in targets.values():
        for seed in target.seeds:
            if seed in (p.read_bytes() for p in VECTORS):
                continue
            target.call(seed)
