"""Recorded teaching: every label a person gave, written as it happens, and replayed as a teacher.

A record is a directory:

- ``record.json``: the header, written once when teaching starts: format and version, the
  domain with its observation size and action count, and the run's config (so the replay
  command can use the same one);
- ``events.jsonl``: one JSON object per label, appended, flushed and fsynced *before* the
  label enters the run, so a crash or a closed tab loses no label the run has learnt from.
  Fields: ``step`` (environment step from 0), ``time`` (Unix seconds of the key press),
  ``state`` (the observation, ``obs_dim`` floats), ``window`` (the eligibility window's
  ``states`` and ``actions``, oldest first, ending with the labelled step), ``action``,
  ``label`` (the person's, in {-1, +1}) and ``expert_label`` (the domain expert's, for
  metrics only: the replay never reads it).

:class:`RecordedTeacher` is a :class:`candere.feedback.channel.FeedbackSource`: at each recorded step
it gives the recorded label. With the record's config and seed the run is the teaching run
again, report for report; with another config (e.g. another algorithm in a Tune grid) the
agent visits other states and the labels are given at the same steps regardless, and
:attr:`RecordedTeacher.mismatches` counts those steps (``feedback/record_mismatches``).
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from candere.environments.domains import Domain

RECORD_FORMAT = "candere-teaching-record"
RECORD_VERSION = 1
HEADER_FILE = "record.json"
EVENTS_FILE = "events.jsonl"


class RecordError(ValueError):
    """A teaching record that cannot be written or replayed here; the message says why."""


@dataclass(frozen=True)
class RecordedEvent:
    """One recorded label."""

    step: int
    """Environment step (from 0) the label is about."""
    time: float
    """Unix time (seconds) of the key press."""
    state: np.ndarray
    """The labelled observation, ``(obs_dim,)`` float32."""
    action: int
    """The agent's action at that step."""
    label: int
    """The person's label, in {-1, +1}."""
    expert_label: int
    """The expert's label of the same (state, action), in {-1, +1}: metrics only."""


class RecordWriter:
    """Appends events to a new record directory; each event is on disk when :meth:`write` returns.

    Args:
        directory: the record's directory; created if missing, refused if it holds a record.
        header: the record's header fields (``domain``, ``obs_dim``, ``n_actions``, ``config``).
    """

    def __init__(self, directory: str | Path, header: dict):
        self.directory = Path(directory)
        if (self.directory / EVENTS_FILE).exists() or (self.directory / HEADER_FILE).exists():
            raise RecordError(f"{self.directory} already holds a teaching record; "
                              "choose a new directory (a record is never appended to by a second run)")
        self.directory.mkdir(parents=True, exist_ok=True)
        full = {"format": RECORD_FORMAT, "version": RECORD_VERSION, "started": time.time(), **header}
        (self.directory / HEADER_FILE).write_text(json.dumps(full, indent=1) + "\n")
        self._file = open(self.directory / EVENTS_FILE, "a", encoding="utf-8")
        self.count = 0

    def write(self, *, step: int, time: float, state: np.ndarray, window_states: np.ndarray,
              window_actions: np.ndarray, action: int, label: int, expert_label: int) -> None:
        """Append one event (shapes: state ``(obs_dim,)``, window ``(k, obs_dim)``, ``(k,)``)."""
        event = {
            "step": int(step), "time": float(time),
            "state": [float(v) for v in np.asarray(state, dtype=np.float32)],
            "window": {"states": np.asarray(window_states, dtype=np.float32).astype(float).tolist(),
                       "actions": [int(a) for a in window_actions]},
            "action": int(action), "label": int(label), "expert_label": int(expert_label),
        }
        self._file.write(json.dumps(event) + "\n")
        self._file.flush()
        os.fsync(self._file.fileno())
        self.count += 1

    def close(self) -> None:
        """Close the events file (every event is already on disk)."""
        self._file.close()


def read_header(directory: str | Path) -> dict:
    """The header of the record in ``directory``; a missing or foreign one is a :class:`RecordError`."""
    path = Path(directory) / HEADER_FILE
    if not path.is_file():
        raise RecordError(f"{directory} is not a teaching record: {HEADER_FILE} is missing")
    try:
        header = json.loads(path.read_text())
    except json.JSONDecodeError as error:
        raise RecordError(f"{path} is not valid JSON: {error}") from None
    if header.get("format") != RECORD_FORMAT or header.get("version") != RECORD_VERSION:
        raise RecordError(f"{path} is not a {RECORD_FORMAT} version {RECORD_VERSION} header")
    return header


def read_events(directory: str | Path, obs_dim: int, n_actions: int) -> list[RecordedEvent]:
    """The record's events, checked against the domain's ``obs_dim`` and ``n_actions``.

    A last line without its newline (the process died while writing it, before the label
    reached the run) is left out; any other bad line is a :class:`RecordError` naming it.
    """
    path = Path(directory) / EVENTS_FILE
    if not path.is_file():
        raise RecordError(f"{directory} is not a teaching record: {EVENTS_FILE} is missing")
    text = path.read_text(encoding="utf-8")
    lines = text.split("\n")
    complete = lines[:-1]  # the part after the last newline is empty or an unfinished write
    events: list[RecordedEvent] = []
    for number, line in enumerate(complete, start=1):
        where = f"{path} line {number}"
        try:
            raw = json.loads(line)
            event = RecordedEvent(int(raw["step"]), float(raw["time"]),
                                  np.asarray(raw["state"], dtype=np.float32), int(raw["action"]),
                                  int(raw["label"]), int(raw["expert_label"]))
        except (json.JSONDecodeError, KeyError, TypeError, ValueError) as error:
            raise RecordError(f"{where}: not a teaching event ({error})") from None
        if event.state.shape != (obs_dim,):
            raise RecordError(f"{where}: the state has {event.state.size} values, "
                              f"the domain's observations have {obs_dim}")
        if not 0 <= event.action < n_actions:
            raise RecordError(f"{where}: action {event.action} is outside the domain's 0..{n_actions - 1}")
        if event.label not in (-1, 1):
            raise RecordError(f"{where}: label {event.label} is not -1 or +1")
        if events and event.step <= events[-1].step:
            raise RecordError(f"{where}: step {event.step} does not follow step {events[-1].step}")
        events.append(event)
    return events


class RecordedTeacher:
    """Replays a teaching record: the recorded label at each recorded step (a FeedbackSource).

    Build it with :meth:`load`, which refuses a record of another domain, observation size or
    action count, with the reason.
    """

    def __init__(self, events: list[RecordedEvent], header: dict | None = None):
        self.events = {event.step: event for event in events}
        self.header = header or {}
        self.mismatches = 0

    @classmethod
    def load(cls, directory: str | Path, domain: Domain) -> RecordedTeacher:
        """The record in ``directory``, checked against ``domain``
        (a :class:`candere.environments.domains.Domain`)."""
        header = read_header(directory)
        expected = (("domain", domain.name), ("obs_dim", domain.obs_dim), ("n_actions", domain.n_actions))
        for key, want in expected:
            if header.get(key) != want:
                raise RecordError(f"the teaching record {directory} has {key} {header.get(key)!r}, "
                                  f"the run's domain has {want!r}; a record replays only on its own domain")
        return cls(read_events(directory, domain.obs_dim, domain.n_actions), header)

    def __len__(self) -> int:
        return len(self.events)

    def label(self, step: int, obs: np.ndarray, action: int, accepting: bool) -> int | None:
        """The recorded label of ``step``, or ``None``; counts steps whose (state, action) differ."""
        event = self.events.get(step)
        if event is None:
            return None
        if accepting and (action != event.action
                          or not np.array_equal(np.asarray(obs, dtype=np.float32), event.state)):
            self.mismatches += 1
        return event.label

    def state_dict(self) -> dict:
        """The mismatch count (the events are the record's)."""
        return {"mismatches": self.mismatches}

    def load_state_dict(self, state: dict) -> None:
        """Restore what :meth:`state_dict` returned."""
        self.mismatches = int(state["mismatches"])


def replay_defaults(directory: str | Path) -> dict:
    """The config to replay the record in ``directory`` with: the teaching run's, with
    ``steps`` = the steps it took (its last report, ``reports.jsonl``) when it reported."""
    header = read_header(directory)
    config = dict(header.get("config") or {})
    reports = Path(directory) / "reports.jsonl"
    if reports.is_file():
        lines = [line for line in reports.read_text(encoding="utf-8").split("\n")[:-1] if line]
        if lines:
            config["steps"] = int(json.loads(lines[-1])["env/steps"])
    config["teacher_record"] = str(directory)
    return config
