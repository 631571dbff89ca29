"""The teaching server's API: one teacher, refusals that change nothing, pause on close, Ctrl-C."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time

import pytest

from candere.teach.app import create_app
from candere.teach.session import TeachingSession
from candere.teachers.record import EVENTS_FILE, read_events
from tests.teach_helpers import teach_config

pytest.importorskip("httpx", reason="starlette's TestClient needs httpx (pip install -e '.[test]')")
from starlette.testclient import TestClient  # noqa: E402


@pytest.fixture
def served(tmp_path, request):
    """A running teaching session (paused, speed 20) and a client of its app."""
    changes = getattr(request, "param", {})
    session = TeachingSession(teach_config(**changes), tmp_path / "record", speed=20, heartbeat_timeout=2.0)
    session.start()
    client = TestClient(create_app(session))
    wait_for(lambda: client.get("/api/state").json()["step"] == 0)
    yield session, client
    session.stop(timeout=60)


def wait_for(condition, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError("timed out waiting")
        time.sleep(0.01)


def step_once(client, token) -> int:
    """Advance the paused run by one step; the new step shown."""
    before = client.get("/api/state").json()["step"]
    assert client.post("/api/control", json={"token": token, "action": "step"}).status_code == 200
    wait_for(lambda: client.get("/api/state").json()["step"] == before + 1)
    return before + 1


def test_a_second_teacher_is_refused_until_the_first_leaves(served):
    session, client = served
    token = client.post("/api/connect").json()["token"]
    second = client.post("/api/connect")
    assert second.status_code == 409
    assert second.json()["error"].startswith("another teacher is already connected to this run")
    assert client.post("/api/leave", json={"token": token}).json() == {"paused": True}
    assert client.post("/api/connect").status_code == 200


@pytest.mark.parametrize(("body", "status", "match"), [
    (b"{not json", 400, "request body must be a JSON object, got invalid JSON"),
    (b"[1, 2]", 400, "request body must be a JSON object, got list"),
    (json.dumps({"step": 0, "label": 1}).encode(), 400, "request is missing token"),
    ("TOKEN", 400, "label must be -1 or \\+1, got 2"),
    ("TOKEN-bool", 400, "label must be -1 or \\+1, got True"),
    ("TOKEN-step", 400, "step must be an integer, got '0'"),
    ("OTHER", 403, "this page is not the run's teacher"),
    ("TOKEN-stale", 409, "step 5 is not the step shown \\(the run is at step 0\\)"),
    (b"x" * 5000, 400, "request body is 5000 bytes; at most 4096"),
])
def test_malformed_and_stale_feedback_is_refused_and_changes_nothing(served, body, status, match):
    session, client = served
    token = client.post("/api/connect").json()["token"]
    payloads = {"TOKEN": {"token": token, "step": 0, "label": 2},
                "TOKEN-bool": {"token": token, "step": 0, "label": True},
                "TOKEN-step": {"token": token, "step": "0", "label": 1},
                "OTHER": {"token": "not-the-token", "step": 0, "label": 1},
                "TOKEN-stale": {"token": token, "step": 5, "label": 1}}
    content = json.dumps(payloads[body]).encode() if isinstance(body, str) else body
    response = client.post("/api/feedback", content=content)
    assert response.status_code == status
    assert re.search(match, response.json()["error"])
    step_once(client, token)
    assert session.run.channel.used == 0 and len(session.run.buffer) == 0 and session.human.labels == 0
    assert client.get("/api/state").json()["refused"] == 1


def test_a_replayed_label_is_refused_and_only_the_first_counts(served):
    session, client = served
    token = client.post("/api/connect").json()["token"]
    press = {"token": token, "step": 0, "label": -1}
    assert client.post("/api/feedback", json=press).json() == {"step": 0, "label": -1}
    again = client.post("/api/feedback", json={**press, "label": 1})
    assert again.status_code == 409 and "step 0 already has a label" in again.json()["error"]
    step_once(client, token)
    late = client.post("/api/feedback", json=press)  # the same request once the step has passed
    assert late.status_code == 409 and "step 0 is not the step shown" in late.json()["error"]
    step_once(client, token)
    assert session.run.channel.used == 1 and list(session.run.buffer.batch([0]).labels) == [-1]
    assert [e.label for e in read_events(session.out, 4, 2)] == [-1]


def test_closing_the_page_pauses_the_run(served):
    session, client = served
    token = client.post("/api/connect").json()["token"]
    client.post("/api/control", json={"token": token, "action": "resume"})
    wait_for(lambda: client.get("/api/state", params={"token": token}).json()["step"] >= 3)
    client.post("/api/leave", json={"token": token})
    state = client.get("/api/state").json()
    assert state["paused"] and not state["connected"]
    time.sleep(0.5)
    assert client.get("/api/state").json()["step"] <= state["step"] + 1  # at most the step being shown


@pytest.mark.integration
def test_a_page_that_stops_polling_counts_as_closed(served):
    session, client = served
    token = client.post("/api/connect").json()["token"]
    client.post("/api/control", json={"token": token, "action": "resume"})
    wait_for(lambda: client.get("/api/state").json()["paused"], timeout=10)  # no heartbeat for 2 s
    assert not client.get("/api/state").json()["connected"]
    stale = client.post("/api/feedback", json={"token": token, "step": 0, "label": 1})
    assert stale.status_code == 403
    assert client.post("/api/connect").status_code == 200  # the seat is free again


@pytest.mark.parametrize(("payload", "status", "match"), [
    ({"action": "jump"}, 400, "unknown control 'jump'; known: pause, resume, step, speed"),
    ({"action": "speed", "speed": 500}, 400,
     "speed must be a number of steps per second in \\[0.25, 60.0\\], got 500"),
    ({"action": "speed", "speed": "fast"}, 400, "got 'fast'"),
])
def test_bad_controls_are_refused(served, payload, status, match):
    _, client = served
    token = client.post("/api/connect").json()["token"]
    response = client.post("/api/control", json={"token": token, **payload})
    assert response.status_code == status and re.search(match, response.json()["error"])


@pytest.mark.parametrize("served", [{"budget": 1}], indirect=True)
def test_no_label_is_taken_once_the_budget_is_spent(served):
    session, client = served
    token = client.post("/api/connect").json()["token"]
    assert client.post("/api/feedback", json={"token": token, "step": 0, "label": 1}).status_code == 200
    step_once(client, token)
    refused = client.post("/api/feedback", json={"token": token, "step": 1, "label": 1})
    assert refused.status_code == 409 and "the feedback budget is spent" in refused.json()["error"]
    assert client.get("/api/state").json()["accepting"] is False
    assert session.run.channel.used == 1


@pytest.mark.integration
def test_ctrl_c_stops_the_server_and_leaves_the_record_complete(tmp_path):
    import httpx

    record = tmp_path / "record"
    command = [sys.executable, "-m", "candere.teach", "--port", "0", "--out", str(record), "--speed", "20",
               "--actor-hidden", "16", "--set", "classifier_pretrain_epochs=3", "--set", "pretrain_size=6",
               "--set", "eval_every=30", "--set", "eval_episodes=1", "--set", "batch_size=2"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        line = process.stdout.readline()
        url = re.search(r"open (http://\S+/)", line)
        assert url, f"no address printed: {line!r} {process.stderr.read() if process.poll() else ''}"
        base = url.group(1)
        token = httpx.post(base + "api/connect").json()["token"]
        given = []
        for _ in range(5):
            step = httpx.get(base + "api/state", params={"token": token}).json()["step"]
            label = 1 if step % 2 else -1
            press = {"token": token, "step": step, "label": label}
            assert httpx.post(base + "api/feedback", json=press).is_success
            given.append((step, label))
            httpx.post(base + "api/control", json={"token": token, "action": "step"})
            wait_for(lambda s=step: httpx.get(base + "api/state").json()["step"] > s)
        step = httpx.get(base + "api/state").json()["step"]
        # pressed, then Ctrl-C at once: the label still counts and is recorded
        httpx.post(base + "api/feedback", json={"token": token, "step": step, "label": 1})
        given.append((step, 1))
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 0, err
    assert "6 labels recorded" in out and f"replay: python -m candere.runs --teacher-record {record}" in out
    events = [json.loads(line) for line in (record / EVENTS_FILE).read_text().splitlines()]
    assert [(e["step"], e["label"]) for e in events] == given
    reports = (record / "reports.jsonl").read_text().splitlines()
    assert json.loads(reports[-1])["feedback/used"] == 6
