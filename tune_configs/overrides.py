"""Grid overrides: run settings given on a grid's command line, and the paper's named sizes.

``python -m candere.tune GRID --set KEY=VALUE`` sets a :class:`candere.config.RunConfig` field
on every trial of the grid, on top of the preset and the condition's variant (the last word).
``--size NAME`` is a named bundle of such settings (:data:`SIZES`, the two readings of the
appendix's "hidden units 1024, layers 2"); an explicit ``--set`` of the same key wins.

Overrides are part of the experiment: each trial's config carries them in its run settings and,
as the canonical :func:`overrides_label` (``actor_hidden=1024+batch_size=256``), under the
orchestration key and condition key ``overrides`` (``""`` for none), and the experiment's folder
name ends in ``-set-<label>``. So a grid with overrides never resumes into, or merges in the
analysis with, the grid without them. The label is made from the settings alone, so
``--size linear2`` and the same settings spelled with ``--set`` name one experiment.

When to use which (docs/orchestration.md): a *preset* is a run size of every grid (seeds,
horizons, checkpointing); a *variant* is a reading of the paper that a grid runs beside others
as one of its conditions; an *override* is a one-off change of any setting for a whole grid.
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass

from candere.settings import SettingError, parse_assignment, setting_text
from tune_configs.figures import CONDITION_KEYS, NO_OVERRIDES

OVERRIDES = "overrides"
"""Trial config key (and analysis column) holding a trial's :func:`overrides_label`."""
REFUSED_KEYS = (*[key for key in CONDITION_KEYS if key not in ("variant", OVERRIDES)], "seed")
"""Settings a grid override may not change: the condition keys (``--only`` selects those) and
the seed (``--seeds``)."""


@dataclass(frozen=True)
class Size:
    """A named set of run settings: one reading of the paper's network and batch sizes."""

    description: str
    settings: dict
    """RunConfig fields (widths as tuples)."""


SIZES: dict[str, Size] = {
    "linear2": Size(
        "the appendix's 'hidden units 1024, layers 2' read as two linear layers: one hidden "
        "layer of 1024 (actor and TAMER's H input -> 1024 -> actions; classifier input -> 64 "
        "-> 2), batch 256",
        {"actor_hidden": (1024,), "batch_size": 256, "classifier_hidden": (64,)}),
    "hidden2": Size(
        "the same read as two hidden layers: actor and H 1024 -> 1024, classifier 64 -> 64, "
        "batch 256 (the paper preset's size)",
        {"actor_hidden": (1024, 1024), "batch_size": 256, "classifier_hidden": (64, 64)}),
}
"""The paper's sizes by name. Both keep RunConfig's learning rates, which are the appendix's
(actor / H 5e-5; classifier online as the domain's), and leave the horizon to the preset."""


class OverrideError(ValueError):
    """A grid override that cannot be taken; the message is one line naming it."""


def parse_overrides(items: list[str], size: str | None = None) -> dict:
    """``--set`` items (``KEY=VALUE``) and an optional ``--size`` name as one settings dict,
    sorted by key; :class:`OverrideError` for an unknown size, a malformed item, an unknown
    setting, a value the setting cannot take, or a condition key or ``seed``."""
    settings: dict = {}
    if size is not None:
        if size not in SIZES:
            raise OverrideError(f"--size {size!r}: unknown size; known sizes: {', '.join(SIZES)}")
        settings.update(SIZES[size].settings)
    for item in items:
        try:
            key, value = parse_assignment(item)
        except SettingError as error:
            raise OverrideError(f"--set {item!r}: {error}") from None
        if key in REFUSED_KEYS:
            instead = "--seeds" if key == "seed" else f"--only {key}=..."
            raise OverrideError(f"--set {item!r}: {key} is a condition key of the grid, not a "
                                f"setting to override; use {instead} to choose it")
        settings[key] = value
    return dict(sorted(settings.items()))


def overrides_label(settings: dict) -> str:
    """The canonical short form of overrides: ``key=value`` joined by ``+`` in key order, each
    value as typed on a command line (``actor_hidden=1024+batch_size=256``); ``""`` for none."""
    return "+".join(f"{key}={setting_text(settings[key])}" for key in sorted(settings))


def parse_label(label: str) -> dict:
    """The settings of an :func:`overrides_label` (its inverse); ``{}`` for ``""``. A ``+``
    inside a value (``1e+20``) is kept: items split only where ``+`` starts ``key=``."""
    if not label:
        return {}
    settings = {}
    for item in re.split(r"\+(?=[a-z_]+=)", label):
        key, value = parse_assignment(item, option="overrides label")
        settings[key] = value
    return settings


def overrides_suffix(settings: dict, hashed: bool = False) -> str:
    """Experiment folder-name suffix: ``-set-<label>``; ``""`` without overrides.
    ``hashed``: ``-set-<n>settings-<12 hex digits of the label's SHA-1>`` instead, for a
    label too long for a folder name (a searched configuration's full-precision values);
    the label itself stays in every trial's ``overrides``."""
    if not settings:
        return ""
    label = overrides_label(settings)
    if hashed:
        return f"-set-{len(settings)}settings-{hashlib.sha1(label.encode()).hexdigest()[:12]}"
    return f"-set-{label}"


def size_name(label: str) -> str | None:
    """The :data:`SIZES` name whose settings have ``label``, or ``None``."""
    for name, size in SIZES.items():
        if overrides_label(size.settings) == label:
            return name
    return None


def apply_overrides(trials: list[dict], settings: dict) -> list[dict]:
    """Each trial config with ``settings`` on top (widths as lists, JSON-friendly) and its
    ``overrides`` label; the configs without overrides keep ``overrides`` = ``""``."""
    label = overrides_label(settings)
    plain = {k: list(v) if isinstance(v, tuple) else v for k, v in settings.items()}
    return [{**config, **plain, OVERRIDES: label} for config in trials]


__all__ = ["NO_OVERRIDES", "OVERRIDES", "SIZES", "OverrideError", "Size", "apply_overrides",
           "overrides_label", "overrides_suffix", "parse_label", "parse_overrides", "size_name"]
