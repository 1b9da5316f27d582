"""Benchmark: upload and verify an ``n_items`` mission to the mock autopilot over loopback UDP.

Each run is what ``blovl upload`` does after the vehicle is found: a fresh session (so the
round-trip probe is included), the upload, the download back and the comparison. The mock
runs as a subprocess (``python -m sitl_mock``) on a free loopback port, with ``--loss`` applied
to every datagram in both directions.

>>> r = run_upload_benchmark(n_items=10, repeats=2)          # doctest: +SKIP
>>> print(format_upload_table([r]))                          # doctest: +SKIP

Command line: ``python -m mavlink_bridge.bench.upload --loss 0,0.2 --flavour ardupilot,px4``.
"""

from __future__ import annotations

import argparse
import logging
import socket
import statistics
import subprocess
import sys
import time
from typing import Any

import numpy as np

from planner import Origin, Plan
from planner.checks import one_of

from ..errors import BridgeError, BridgeInputError
from ..link import Identity, open_link, wait_for_autopilot
from ..mission import FLAVOURS, MissionOptions, to_mission_items
from ..session import Session

__all__ = ["benchmark_mission", "format_upload_table", "run_upload_benchmark"]

log = logging.getLogger(__name__)

_ORIGIN = Origin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0)


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def benchmark_mission(n_items: int, flavour: str, *, seed: int = 0) -> list:
    """A mission of exactly ``n_items`` items: home (ArduPilot), takeoff and waypoints."""
    fixed = 2 if flavour == "ardupilot" else 1
    if n_items < fixed + 2:
        raise BridgeInputError(f"n_items: at least {fixed + 2} for {flavour}, got {n_items}")
    rng = np.random.default_rng(seed)
    k = n_items - fixed
    w = np.column_stack([rng.uniform(-2000, 2000, k), rng.uniform(-2000, 2000, k),
                         rng.uniform(10, 200, k)])
    items = to_mission_items(Plan(waypoints=w, planner="bench", origin=_ORIGIN),
                             options=MissionOptions(flavour=flavour))
    assert len(items) == n_items
    return items


def run_upload_benchmark(*, n_items: int = 100, loss: float = 0.0, repeats: int = 10,
                         flavour: str = "ardupilot", seed: int = 1) -> dict:
    """Upload and verify ``repeats`` times; per-run seconds, median/min/max, retries.

    Returns a dict with ``n_items``, ``loss``, ``flavour``, ``repeats``, ``runs_s``,
    ``median_s``, ``min_s``, ``max_s``, ``retries`` (per run), ``attempts`` (per run) and
    ``failures`` (runs that ended in an UploadError; their time is in ``runs_s`` too).
    """
    one_of(flavour, FLAVOURS, "flavour", "autopilot flavour", BridgeInputError)
    if not 0.0 <= loss < 1.0:
        raise BridgeInputError(f"loss: must be in [0, 1), got {loss!r}")
    if repeats < 1:
        raise BridgeInputError(f"repeats: must be >= 1, got {repeats!r}")
    items = benchmark_mission(n_items, flavour)
    port = _free_udp_port()
    home = f"{_ORIGIN.lat_deg},{_ORIGIN.lon_deg},{_ORIGIN.alt_m}"
    mock = subprocess.Popen(
        [sys.executable, "-m", "sitl_mock", "--link", f"udpout:127.0.0.1:{port}",
         "--flavour", flavour, "--loss", str(loss), "--seed", str(seed), "--home", home],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    runs: list[float] = []
    retries: list[int] = []
    attempts: list[int] = []
    failures = 0
    try:
        with open_link(f"udpin:127.0.0.1:{port}", identity=Identity.companion()) as link:
            vehicle = wait_for_autopilot(link, timeout_s=20.0)
            for _ in range(repeats):
                session = Session(link, vehicle)
                t0 = time.perf_counter()
                try:
                    report = session.upload_verified(items, flavour=flavour)
                except BridgeError as exc:
                    log.warning("benchmark run failed: %s", exc)
                    failures += 1
                    attempts.append(0)
                else:
                    attempts.append(report.attempts)
                runs.append(time.perf_counter() - t0)
                retries.append(session.retries_total)
    finally:
        mock.terminate()
        try:
            mock.wait(10)
        except subprocess.TimeoutExpired:
            mock.kill()
            mock.wait()
    return {"n_items": n_items, "loss": loss, "flavour": flavour, "repeats": repeats,
            "runs_s": runs, "median_s": statistics.median(runs), "min_s": min(runs),
            "max_s": max(runs), "retries": retries, "attempts": attempts,
            "failures": failures}


def format_upload_table(results: list[dict]) -> str:
    """A text table of benchmark results, one row per run of :func:`run_upload_benchmark`."""
    head = (f"{'flavour':<10} {'items':>5} {'loss':>5} {'runs':>4} {'median s':>9} "
            f"{'min s':>7} {'max s':>7} {'retries':>12} {'failed':>6}")
    rows = [head, "-" * len(head)]
    for r in results:
        rt = r["retries"]
        spread = f"{statistics.median(rt):g} ({min(rt)}-{max(rt)})" if rt else "-"
        rows.append(f"{r['flavour']:<10} {r['n_items']:>5} {r['loss']:>5.2f} {r['repeats']:>4} "
                    f"{r['median_s']:>9.3f} {r['min_s']:>7.3f} {r['max_s']:>7.3f} "
                    f"{spread:>12} {r['failures']:>6}")
    return "\n".join(rows)


def _floats(text: str) -> list[float]:
    return [float(x) for x in text.split(",") if x.strip()]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m mavlink_bridge.bench.upload",
                                description="Upload-and-verify benchmark against the mock.")
    p.add_argument("--items", type=int, default=100)
    p.add_argument("--loss", type=_floats, default=[0.0, 0.2], help="e.g. 0,0.2")
    p.add_argument("--repeats", type=int, default=10)
    p.add_argument("--flavour", default="ardupilot,px4")
    p.add_argument("--json", default=None, help="also write the results here")
    args = p.parse_args(argv)
    results: list[dict[str, Any]] = []
    for flavour in (f.strip() for f in args.flavour.split(",") if f.strip()):
        for loss in args.loss:
            results.append(run_upload_benchmark(n_items=args.items, loss=loss,
                                                repeats=args.repeats, flavour=flavour))
    print(format_upload_table(results))
    if args.json:
        from planner.io import write_json_atomic

        write_json_atomic(args.json, results)
    return 0


if __name__ == "__main__":
    sys.exit(main())
