"""One text parser per :class:`candere.config.RunConfig` field, derived from the field's type.

Every command line that takes a run setting as text goes through :func:`parse_setting`: the
typed options of ``python -m candere.runs`` (``--actor-hidden 64,64``), its ``--set KEY=VALUE``,
the teaching page's options and a grid's ``python -m candere.tune ... --set KEY=VALUE``. So a
value means the same everywhere, and a refused value gets the same one-line message
everywhere, naming the setting, the text and what the setting takes.

How text becomes a value, by the field's type:

* widths (``tuple[int, ...]``): ``64,64``, ``64`` (one layer) or a JSON list ``[64, 64]``;
* ``budget``: an integer >= 0, ``unlimited`` (also ``none``, ``inf``) or ``default``;
* fields with a fixed set of values (:data:`candere.config.FIELD_CHOICES`, ``domain``,
  ``algorithm``): one of them;
* a union (``float | str | None``): ``none`` / ``null`` where ``None`` is allowed, then each
  member type in order (``int``, ``float``, then ``str`` takes any text);
* ``assumed_noise``: a rate or ``estimate``;
* a JSON string literal (``"sample"``) is read as its text.

Range checks (``noise`` in [0, 0.5), widths >= 1, ...) stay in :meth:`RunConfig.validate`,
whose messages also name the setting and the value.
"""

from __future__ import annotations

import functools
import json
import typing
from dataclasses import fields

from candere.config import DOMAIN_DEFAULT, ESTIMATE, FIELD_CHOICES, RunConfig

NONE_WORDS = ("none", "null")
"""Texts meaning ``None`` for a field that allows it."""
UNLIMITED_WORDS = ("unlimited", "none", "inf")
"""Texts meaning an unlimited ``budget``."""
WIDTH_FIELDS = ("actor_hidden", "classifier_hidden")


class SettingError(ValueError):
    """A setting's text cannot become a value; the message names the setting, the text and
    what the setting takes."""


def setting_names() -> tuple[str, ...]:
    """Every RunConfig field name, in declaration order."""
    return tuple(field.name for field in fields(RunConfig))


@functools.cache
def _hints() -> dict[str, object]:
    return typing.get_type_hints(RunConfig)


def _choices(name: str) -> tuple[str, ...] | None:
    if name in FIELD_CHOICES:
        return FIELD_CHOICES[name]
    if name == "domain":
        from candere.environments.domains import domain_names

        return tuple(domain_names())
    if name == "algorithm":
        from candere.algorithms import ALGORITHMS

        return tuple(ALGORITHMS)
    return None


def expected(name: str) -> str:
    """What field ``name`` takes, in words (the end of every refusal message)."""
    if name in WIDTH_FIELDS:
        return "comma-separated hidden-layer widths, each an integer >= 1 (e.g. 64,64 or 1024)"
    if name == "budget":
        return "an integer >= 0 (labels), 'unlimited' or 'default' (the domain's)"
    if name == "assumed_noise":
        return f"a rate in [0, 0.5), none or {ESTIMATE!r}"
    choices = _choices(name)
    hint = _hints()[name]
    members = typing.get_args(hint) or (hint,)
    nullable = type(None) in members
    if choices is not None:
        return "one of " + ", ".join(choices) + (" or none" if nullable else "")
    kinds = [kind for kind in members if kind is not type(None)]
    words = [{int: "an integer", float: "a number", str: "a word"}[kind] for kind in kinds]
    return " or ".join(words + (["none"] if nullable else []))


def _refuse(name: str, text: str) -> SettingError:
    return SettingError(f"{name}={text!r}: expected {expected(name)}")


def _widths(name: str, text: str) -> tuple[int, ...]:
    stripped = text.strip()
    try:
        if stripped.startswith("["):
            values = json.loads(stripped)
            if not isinstance(values, list) or any(isinstance(v, bool) or not isinstance(v, int)
                                                   for v in values):
                raise ValueError
            widths = tuple(values)
        else:
            widths = tuple(int(part) for part in stripped.split(","))
    except ValueError:
        raise _refuse(name, text) from None
    if not widths or min(widths) < 1:
        raise _refuse(name, text)
    return widths


def _budget(text: str) -> int | str | None:
    if text.lower() in UNLIMITED_WORDS:
        return None
    if text == DOMAIN_DEFAULT:
        return DOMAIN_DEFAULT
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise _refuse("budget", text)
    return value


def parse_setting(name: str, text: str) -> object:
    """The value of RunConfig field ``name`` written as ``text`` on a command line.

    Raises :class:`SettingError` for an unknown ``name`` (listing the known ones) or a text
    the field's type cannot take (naming ``name``, ``text`` and what is allowed).
    """
    if name not in setting_names():
        raise SettingError(f"unknown run setting {name!r}; known settings: "
                           f"{', '.join(sorted(setting_names()))}")
    text = str(text)
    if len(text) >= 2 and text[0] == text[-1] == '"':
        try:
            text = str(json.loads(text))  # a JSON string literal, as "--set key=\"word\""
        except json.JSONDecodeError:
            pass
    if name in WIDTH_FIELDS:
        return _widths(name, text)
    if name == "budget":
        return _budget(text)
    hint = _hints()[name]
    members = typing.get_args(hint) or (hint,)
    if type(None) in members and text.lower() in NONE_WORDS:
        return None
    choices = _choices(name)
    if choices is not None:
        if text not in choices:
            raise _refuse(name, text)
        return text
    if name == "assumed_noise" and text == ESTIMATE:
        return ESTIMATE
    for kind in (kind for kind in members if kind is not type(None)):
        if kind is str and name == "assumed_noise":
            continue  # only ESTIMATE, handled above
        try:
            return kind(text)
        except ValueError:
            continue
    raise _refuse(name, text)


def parse_assignment(item: str, option: str = "--set") -> tuple[str, object]:
    """``"KEY=VALUE"`` -> ``(KEY, parsed VALUE)``; :class:`SettingError` naming ``option`` if
    the item is not ``KEY=VALUE``, else as :func:`parse_setting`."""
    key, sep, value = item.partition("=")
    if not sep or not key.strip():
        raise SettingError(f"{option} takes KEY=VALUE, got {item!r}")
    return key.strip(), parse_setting(key.strip(), value)


def setting_text(value: object) -> str:
    """A value as it is typed on a command line (widths ``64,64``, ``None`` as ``none``), the
    inverse of :func:`parse_setting` for the values it returns."""
    if isinstance(value, (tuple, list)):
        return ",".join(str(v) for v in value)
    if value is None:
        return "none"
    if isinstance(value, float):
        return repr(value)
    return str(value)
