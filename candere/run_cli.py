"""``python -m candere.run``: one run in the foreground, metrics as JSON lines.

The way a researcher debugs one configuration before a grid::

    python -m candere.run --domain cartpole --algorithm candere_coach --noise 0.3 \\
        --steps 10000 --seed 0 --actor-hidden 256,256 --out run.jsonl

Every :class:`candere.config.RunConfig` field can also be set with ``--set key=value``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from contextlib import nullcontext

from candere.algorithms import ALGORITHMS
from candere.config import DOMAIN_DEFAULT, RunConfig
from candere.domains import domain_names


def _budget(text: str):
    if text.lower() in ("none", "unlimited", "inf"):
        return None
    if text == DOMAIN_DEFAULT:
        return DOMAIN_DEFAULT
    return int(text)


def _widths(text: str) -> tuple[int, ...]:
    return tuple(int(v) for v in text.split(",") if v)


def _json_value(text: str):
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def parse_config(argv: list[str] | None) -> tuple[RunConfig, argparse.Namespace]:
    """Parse the command line into a validated :class:`RunConfig` and the other options."""
    parser = argparse.ArgumentParser(prog="python -m candere.run", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--domain", default="cartpole", choices=domain_names())
    parser.add_argument("--algorithm", default="candere_coach", choices=list(ALGORITHMS))
    parser.add_argument("--noise", type=float, default=0.3, help="feedback noise rate in [0, 0.5)")
    parser.add_argument("--steps", type=int, default=10_000, help="environment steps")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--budget", type=_budget, default=DOMAIN_DEFAULT,
                        help="max labels; 'unlimited'; 'default' = the domain's (CartPole 1000)")
    parser.add_argument("--pretrain-size", type=int, default=None, help="pretraining states")
    parser.add_argument("--actor-hidden", type=_widths, default=None, help="e.g. 256,256")
    parser.add_argument("--eval-every", type=int, default=None, help="steps between evaluations")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="any RunConfig field (value parsed as JSON when it can be)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads")
    parser.add_argument("--out", default=None, help="JSON-lines file (default: stdout)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--teacher-record", default=None, metavar="DIR",
                        help="replay a teaching record (python -m candere.teach) as the teacher; "
                        "the teaching run's config and steps are the defaults")
    record_config = _record_defaults(parser, argv)
    args = parser.parse_args(argv)
    values = {**record_config, "domain": args.domain, "algorithm": args.algorithm, "noise": args.noise,
              "steps": args.steps, "seed": args.seed, "budget": args.budget}
    if args.pretrain_size is not None:
        values["pretrain_size"] = args.pretrain_size
    if args.actor_hidden is not None:
        values["actor_hidden"] = args.actor_hidden
    if args.eval_every is not None:
        values["eval_every"] = args.eval_every
    for item in args.set:
        key, sep, value = item.partition("=")
        if not sep:
            parser.error(f"--set takes KEY=VALUE, got {item!r}")
        values[key] = _json_value(value)
    try:
        config = RunConfig.from_dict(values)
        if config.teacher_record is not None:  # a record of another domain is refused here, with why
            from candere.domains import get_domain
            from candere.teachers.record import RecordedTeacher

            RecordedTeacher.load(config.teacher_record, get_domain(config.domain))
    except (ValueError, TypeError) as error:
        parser.error(str(error))
    return config, args


def _record_defaults(parser: argparse.ArgumentParser, argv: list[str] | None) -> dict:
    """With ``--teacher-record DIR``: the record's config (its options become the parser's
    defaults, so the command line overrides them); else ``{}``."""
    known, _ = parser.parse_known_args(argv)
    if known.teacher_record is None:
        return {}
    from candere.teachers.record import RecordError, replay_defaults

    try:
        config = replay_defaults(known.teacher_record)
    except RecordError as error:
        parser.error(str(error))
    defaults = {key: config[key] for key in ("domain", "algorithm", "noise", "steps", "seed", "budget",
                                              "pretrain_size", "actor_hidden", "eval_every") if key in config}
    if "actor_hidden" in defaults:
        defaults["actor_hidden"] = tuple(defaults["actor_hidden"])
    parser.set_defaults(**defaults)
    return config


def _clean(metrics: dict) -> dict:
    return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in metrics.items()}


def main(argv: list[str] | None = None) -> int:
    """Run one configuration; one JSON line per evaluation window. Returns the exit code."""
    config, args = parse_config(argv)
    import torch
    from tqdm import tqdm

    from candere.run import Run

    torch.set_num_threads(args.threads)
    run = Run(config)
    chunk = run.config.eval_every
    with (open(args.out, "w") if args.out else nullcontext(sys.stdout)) as out:
        bar = tqdm(total=config.steps, unit="step", disable=args.no_progress, file=sys.stderr)
        while run.steps < config.steps:
            metrics = run.advance(min(chunk, config.steps - run.steps))
            out.write(json.dumps(_clean(metrics)) + "\n")
            out.flush()
            bar.update(metrics["env/steps"] - bar.n)
            bar.set_postfix(ret=f"{metrics['eval/return_mean']:.1f}", fb=metrics["feedback/used"])
        bar.close()
    return 0
