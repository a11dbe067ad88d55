"""The valid example scene.json shared by the Python and TypeScript manifest tests."""

from __future__ import annotations

import json
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parent.parent / "shared-formats" / "examples" / "scene.json"


def example_manifest() -> dict:
    return json.loads(EXAMPLE.read_text(encoding="utf-8"))
