"""The embedded local Ray is lean: no autoscaler monitor, no log monitor, dashboard processes
in minimal mode, and the patched Ray internals are restored after start-up. The Ray runs in
a subprocess of its own session, killed by session id at the end."""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from tests.test_tune_ray import kill_sessions

ROOT = Path(__file__).resolve().parents[1]

SCRIPT = """
import os, sys
from candere.tune.cluster import connect
import ray
from ray._private import parameter, utils
init, check = parameter.RayParams.__init__, utils.get_dashboard_dependency_error
connect(None, temp_dir=sys.argv[1], lean=sys.argv[2] == "lean")
assert parameter.RayParams.__init__ is init and utils.get_dashboard_dependency_error is check
assert ray.get(ray.remote(lambda: 1).remote()) == 1
sid = os.getsid(0)
for entry in os.listdir("/proc"):
    if entry.isdigit():
        try:
            if os.getsid(int(entry)) == sid:
                print(open(f"/proc/{entry}/cmdline").read().replace("\\0", " "))
        except OSError:
            pass
ray.shutdown()
"""


def _processes(mode: str) -> str:
    base = tempfile.mkdtemp(prefix="rl", dir="/tmp")
    process = subprocess.Popen([sys.executable, "-c", SCRIPT, f"{base}/ray", mode], cwd=ROOT,
                               start_new_session=True, stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True)
    try:
        output, _ = process.communicate(timeout=180)
        assert process.returncode == 0, output[-3000:]
        return output
    finally:
        kill_sessions([process.pid])
        shutil.rmtree(base, ignore_errors=True)


def test_the_local_ray_starts_without_monitors_and_with_a_minimal_dashboard():
    lean = _processes("lean")
    assert "raylet" in lean and "gcs_server" in lean
    assert "autoscaler/_private/monitor.py" not in lean and "log_monitor.py" not in lean
    dashboard = [line for line in lean.splitlines() if "dashboard/dashboard.py" in line]
    assert dashboard and all("--minimal" in line for line in dashboard)
    full = _processes("full")
    assert "autoscaler/_private/monitor.py" in full and "log_monitor.py" in full
