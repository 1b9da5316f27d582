"""Reading and writing scenario and plan files: the only module of the planner that touches files.

Writes are atomic (a temporary file in the same folder, then a rename), so a failed run never
leaves a half-written file.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

from .errors import ScenarioError
from .result import Plan
from .scenario import Scenario, scenario_from_geojson

__all__ = [
    "load_plan",
    "load_scenario",
    "read_json",
    "save_plan",
    "save_scenario",
    "write_bytes_atomic",
    "write_json_atomic",
]


def read_json(path: str | os.PathLike) -> Any:
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ScenarioError(f"{p}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{p}: cannot read ({exc})") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise ScenarioError(
            f"{p}: not valid JSON ({exc.msg} at line {exc.lineno} column {exc.colno})") from None


def load_scenario(path: str | os.PathLike, **geojson_overrides: Any) -> Scenario:
    """Load a scenario JSON file (ARCHITECTURE.md) or a GeoJSON FeatureCollection."""
    data = read_json(path)
    try:
        if isinstance(data, dict) and data.get("type") == "FeatureCollection":
            return scenario_from_geojson(data, **geojson_overrides)
        return Scenario.from_dict(data)
    except ScenarioError as exc:
        raise ScenarioError(f"{Path(path)}: {exc}") from None


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> None:
    p = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", dir=str(p.parent or Path(".")))
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        # mkstemp makes the file private; give it the mode an ordinary open() would
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def write_json_atomic(path: str | os.PathLike, obj: Any) -> None:
    write_bytes_atomic(path, (json.dumps(obj, indent=1) + "\n").encode("utf-8"))


def save_scenario(scenario: Scenario, path: str | os.PathLike) -> None:
    write_json_atomic(path, scenario.to_dict())


def load_plan(path: str | os.PathLike) -> Plan:
    data = read_json(path)
    try:
        return Plan.from_dict(data)
    except ScenarioError as exc:
        raise ScenarioError(f"{Path(path)}: {exc}") from None


def save_plan(plan: Plan, path: str | os.PathLike) -> None:
    write_json_atomic(path, plan.to_dict())
