"""The embedded local Ray is lean: no autoscaler monitor, no log monitor, dashboard processes
in minimal mode, and the patched Ray internals are restored after start-up; without those
internals (another Ray), one warning line and Ray's default start. The Ray runs in a
subprocess of its own session, killed by session id at the end."""

from __future__ import annotations

import io
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
from ray._private import parameter, utils

from candere.tune.cluster import LEAN_HOOKS, lean_ray
from tests.test_tune_ray import kill_sessions

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[1]

SCRIPT = """
import os, sys
from candere.tune.cluster import connect
import ray
from ray._private import parameter, utils
init, check = parameter.RayParams.__init__, utils.get_dashboard_dependency_error
if sys.argv[2] == "no-hooks":
    # Another Ray layout, as candere sees it: ray._private.parameter cannot be imported (Ray's
    # own code reaches it as an attribute of ray._private, so Ray still starts).
    sys.modules["ray._private.parameter"] = None
connect(None, temp_dir=sys.argv[1], lean=sys.argv[2] != "full")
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


def test_without_rays_private_functions_the_start_is_rays_default_with_one_warning():
    output = _processes("no-hooks")
    warning = [line for line in output.splitlines() if line.startswith("warning:")]
    assert len(warning) == 1 and f"lacks {LEAN_HOOKS[0]}:" in warning[0], output[-3000:]
    assert "raylet" in output and "gcs_server" in output
    assert "autoscaler/_private/monitor.py" in output and "log_monitor.py" in output
    dashboard = [line for line in output.splitlines() if "dashboard/dashboard.py" in line]
    assert dashboard and not any("--minimal" in line for line in dashboard)


class _OtherRayParams:
    def __init__(self, node_ip_address=None):  # no no_monitor / include_log_monitor
        self.node_ip_address = node_ip_address


@pytest.mark.parametrize("missing", ["RayParams", "RayParams arguments", "dependency check"])
def test_lean_ray_warns_once_and_patches_nothing_when_a_private_function_is_missing(
        monkeypatch, missing):
    if missing == "RayParams":
        monkeypatch.delattr(parameter, "RayParams")
    elif missing == "RayParams arguments":
        monkeypatch.setattr(parameter, "RayParams", _OtherRayParams)
    else:
        monkeypatch.delattr(utils, "get_dashboard_dependency_error")
    before = (getattr(parameter, "RayParams", None), vars(_OtherRayParams).get("__init__"),
              getattr(utils, "get_dashboard_dependency_error", None))
    out = io.StringIO()
    with lean_ray(warn=out):
        during = (getattr(parameter, "RayParams", None), vars(_OtherRayParams).get("__init__"),
                  getattr(utils, "get_dashboard_dependency_error", None))
    lines = out.getvalue().splitlines()
    expected = LEAN_HOOKS[1] if missing == "dependency check" else LEAN_HOOKS[0]
    assert len(lines) == 1 and lines[0].startswith("warning: Ray ") and expected in lines[0]
    assert "starts with its default processes" in lines[0]
    assert during == before


def test_lean_ray_patches_silently_and_restores_when_the_functions_are_there():
    init, check = parameter.RayParams.__init__, utils.get_dashboard_dependency_error
    out = io.StringIO()
    with lean_ray(warn=out):
        assert parameter.RayParams.__init__ is not init
        assert isinstance(utils.get_dashboard_dependency_error(), ImportError)
    assert out.getvalue() == ""
    assert parameter.RayParams.__init__ is init and utils.get_dashboard_dependency_error is check
