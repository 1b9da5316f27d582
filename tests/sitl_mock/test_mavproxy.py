"""MAVProxy, driven through its stdin, as a second independent client of the running mock.

MAVProxy listens (``--master=udpin:127.0.0.1:PORT``), the mock sends to it. The test waits
for MAVProxy's own lines: "Detected vehicle" once the link is up, "Loaded N waypoints in"
once it has sent the last item the vehicle asked for, and the listing of ``wp list``.

MAVProxy's text console, reading a pipe, sometimes holds its output back until the next input
line arrives; an empty line whenever it is quiet keeps it flowing (empty lines do nothing).
"""

from __future__ import annotations

import os
import select
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sitl_mock.geo import LocalFrame

from .procs import free_udp_port, running_mock

pytestmark = pytest.mark.network

HOME = (47.397742, 8.545594, 488.0)
FRAME = LocalFrame(*HOME)


def mavproxy_command() -> list[str] | None:
    script = shutil.which("mavproxy.py") or str(Path(sys.executable).with_name("mavproxy.py"))
    return [sys.executable, script] if os.path.exists(script) else None


class MavProxy:
    def __init__(self, port: int, workdir: Path) -> None:
        cmd = mavproxy_command()
        assert cmd is not None
        self.proc = subprocess.Popen(
            [*cmd, f"--master=udpin:127.0.0.1:{port}", "--no-state", "--mav20",
             "--default-modules=wp,mode,cmdlong,arm,rally,fence"],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            bufsize=1, cwd=workdir, env=dict(os.environ, PYTHONUNBUFFERED="1"))
        self.output: list[str] = []
        self._pending: list[str] = []
        self._partial = ""

    def send(self, line: str) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()

    def expect(self, predicate, timeout_s: float = 15.0) -> str:
        """The first output line for which ``predicate(line)`` holds."""
        assert self.proc.stdout is not None
        fd = self.proc.stdout.fileno()
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            while self._pending:
                line = self._pending.pop(0)
                self.output.append(line)
                if predicate(line):
                    return line
            ready, _, _ = select.select([fd], [], [], 0.2)
            if not ready:
                self.send("")  # see the module docstring
                continue
            chunk = os.read(fd, 65536)  # never blocks on a prompt without a newline
            if not chunk:
                break
            self._partial += chunk.decode(errors="replace")
            *lines, self._partial = self._partial.split("\n")
            self._pending += [line.rstrip() for line in lines]
        raise AssertionError("MAVProxy said:\n" + "\n".join(self.output[-30:]))

    def close(self) -> None:
        self.proc.kill()
        self.proc.wait(timeout=5)


@pytest.mark.skipif(mavproxy_command() is None, reason="MAVProxy (test extra) not installed")
def test_mavproxy_uploads_and_lists_a_mission(tmp_path):
    waypoints = [(0, 0, 10), (0, 50, 10), (50, 50, 12)]
    lines = ["QGC WPL 110", f"0\t1\t0\t16\t0\t0\t0\t0\t{HOME[0]}\t{HOME[1]}\t{HOME[2]}\t1"]
    for seq, (e, n, up) in enumerate(waypoints, start=1):
        lat, lon = FRAME.to_geodetic(e, n)
        command = 22 if seq == 1 else 16
        lines.append(f"{seq}\t0\t3\t{command}\t0\t0\t0\t0\t{lat:.7f}\t{lon:.7f}\t{up}\t1")
    (tmp_path / "plan.waypoints").write_text("\n".join(lines) + "\n")
    port = free_udp_port()
    with running_mock("--link", f"udpout:127.0.0.1:{port}", "--speedup", "5"):
        mp = MavProxy(port, tmp_path)
        try:
            mp.expect(lambda line: "Detected vehicle 1:1" in line)
            mp.send("wp load plan.waypoints")
            mp.expect(lambda line: "Loaded 4 waypoints in" in line)
            mp.send("wp list")
            last_lat, last_lon = FRAME.to_geodetic(50, 50)
            where = f"{last_lat:.7f}000 {last_lon:.7f}000"  # MAVProxy prints 10 decimals
            listing = mp.expect(lambda line: where in line)
            # MAVProxy prints: command frame lat lon alt ...; ArduPilot gives frame 3 back.
            command, frame, _lat, _lon, alt = listing.split()[:5]
            assert (int(command), int(frame), float(alt)) == (16, 3, 12.0)
            home = next(line for line in mp.output if line.lstrip().startswith("16 0 "))
            assert f"{HOME[0]:.6f}" in home and "488" in home
        finally:
            mp.close()
