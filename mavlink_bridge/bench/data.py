"""Where the benchmarks find the shared Manhattan data set."""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import BridgeInputError

_DEFAULT = Path(__file__).resolve().parents[2].parent / "shared" / "data" / \
    "osm-manhattan-ues" / "scenario.json"


def manhattan_path() -> Path:
    """``$BLOVL_MANHATTAN`` or ``../shared/data/osm-manhattan-ues/scenario.json`` beside the
    checkout."""
    p = Path(os.environ.get("BLOVL_MANHATTAN", _DEFAULT))
    if not p.exists():
        raise BridgeInputError(f"Manhattan scenario not found at {p}; set BLOVL_MANHATTAN")
    return p
