"""python -m candere.run: one run in the foreground, metrics as JSON lines.

The way to debug one configuration before a grid:

    python -m candere.run --domain cartpole --algorithm candere_coach --noise 0.3 \\
        --steps 10000 --seed 0 --actor-hidden 256,256 --out run.jsonl

Every RunConfig field (candere/config.py) can also be set with --set key=value.
"""

from __future__ import annotations

import argparse
import json
import math
import shlex
import sys
from contextlib import nullcontext

from candere.algorithms import ALGORITHMS
from candere.cli import (
    EXIT_BAD_INPUT,
    HelpFormatter,
    OneLineParser,
    bad_input,
    check_output_file,
    package_version,
)
from candere.config import DOMAIN_DEFAULT, DOMAIN_HYPERPARAMETERS, RunConfig
from candere.domains import domain_names

PROG = "python -m candere.run"
PROGRESS_SMOOTHING = 0.3
"""tqdm's ``smoothing``: the rate behind the remaining time is an exponential moving average
that weighs the latest refresh by 0.3, so the estimate follows the recent speed (the steps
slow down once updates start, and again as the network learns)."""

EPILOG = f"""\
output:
  JSON lines on --out (or stdout). The first line is the run's header:
    {{"config": {{...every RunConfig field, defaults resolved...}}, "commit": ...,
     "candere_version": ..., "command": ...}}
  then one line per --eval-every steps with the metrics of candere/metrics.py
  (env/steps, eval/return_mean, feedback/used, ...; NaN is written as null).

progress bar (stderr; --no-progress turns it off):
  33%|###   | 3300/10000 [00:41<01:25, 78.4step/s, return 21.3, labels 330/1000]
  3300/10000   environment steps taken / planned; the bar moves with every step
  [00:41<01:25 time elapsed < time remaining: the steps left divided by the recent rate
               (an exponential moving average, smoothing {PROGRESS_SMOOTHING})
  78.4step/s   that recent rate
  return 21.3  mean return of the latest evaluation of the greedy policy (every
               --eval-every steps; ? before the first)
  labels 330/1000  teacher labels used so far / the budget (no /N when unlimited)

exit codes: 0 done; 2 bad input (one line on stderr, nothing written)."""


def _domain_defaults(key: str) -> str:
    return ", ".join(f"{domain} {values[key]}" for domain, values in DOMAIN_HYPERPARAMETERS.items())


def _budget(text: str) -> int | str | None:
    """``--budget``: an integer >= 0, ``unlimited`` (also ``none``, ``inf``) or ``default``."""
    if text.lower() in ("none", "unlimited", "inf"):
        return None
    if text == DOMAIN_DEFAULT:
        return DOMAIN_DEFAULT
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a budget; expected an integer >= 0 (labels), 'unlimited' or "
            f"'default' (the domain's: {_domain_defaults('budget')})")
    return value


def _widths(text: str) -> tuple[int, ...]:
    """``--actor-hidden``: comma-separated hidden-layer widths, each an integer >= 1."""
    try:
        widths = tuple(int(v) for v in text.split(","))
    except ValueError:
        widths = ()
    if not widths or min(widths) < 1:
        raise argparse.ArgumentTypeError(
            f"{text!r}: expected comma-separated hidden-layer widths, each an integer >= 1 "
            "(e.g. 256,256)")
    return widths


def _int_at_least(minimum: int):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = minimum - 1
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{text!r}: expected an integer >= {minimum}")
        return value

    parse.__name__ = f"integer >= {minimum}"
    return parse


def _json_value(text: str):
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def apply_set_options(parser: argparse.ArgumentParser, values: dict, items: list[str]) -> None:
    """Put each ``--set KEY=VALUE`` into ``values`` (VALUE parsed as JSON when it can be);
    a malformed item is a one-line parser error."""
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            parser.error(f"--set takes KEY=VALUE, got {item!r}")
        values[key] = _json_value(value)


def build_parser() -> argparse.ArgumentParser:
    """The command line (every option's default is in its help)."""
    defaults = RunConfig()
    parser = OneLineParser(prog=PROG, description=__doc__, epilog=EPILOG,
                           formatter_class=HelpFormatter)
    parser.add_argument("--domain", default="cartpole", choices=domain_names(),
                        help="the environment (default: cartpole)")
    parser.add_argument("--algorithm", default="candere_coach", choices=list(ALGORITHMS),
                        help="the learner and its filter (default: candere_coach)")
    parser.add_argument("--noise", type=float, default=0.3,
                        help="feedback noise rate in [0, 0.5): each label is flipped with this "
                        "probability (default: 0.3)")
    parser.add_argument("--steps", type=int, default=10_000,
                        help="environment steps to run (default: 10000)")
    parser.add_argument("--seed", type=_int_at_least(0), default=0,
                        help="seed of every random draw of the run: the same seed and settings "
                        "give the same numbers (default: 0)")
    parser.add_argument("--budget", type=_budget, default=DOMAIN_DEFAULT,
                        help="most teacher labels: an integer >= 0, 'unlimited', or 'default' = "
                        f"the domain's ({_domain_defaults('budget')}) (default: default)")
    parser.add_argument("--pretrain-size", type=int, default=None,
                        help="states in the classifier's pretraining dataset (default: the "
                        f"domain's: {_domain_defaults('pretrain_size')})")
    parser.add_argument("--actor-hidden", type=_widths, default=None, metavar="W[,W...]",
                        help="hidden widths of the actor / H-model, e.g. 256,256 (default: "
                        f"{','.join(map(str, defaults.actor_hidden))}, the paper's)")
    parser.add_argument("--eval-every", type=int, default=None,
                        help="environment steps between evaluations and JSON lines "
                        f"(default: {defaults.eval_every})")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="any RunConfig field, e.g. --set batch_size=64 (value parsed as "
                        "JSON when it can be; repeatable)")
    parser.add_argument("--threads", type=_int_at_least(1), default=1,
                        help="torch threads (default: 1)")
    parser.add_argument("--out", default=None,
                        help="JSON-lines file in an existing folder (default: stdout)")
    parser.add_argument("--no-progress", action="store_true",
                        help="no progress bar on stderr (default: shown)")
    parser.add_argument("--teacher-record", default=None, metavar="DIR",
                        help="replay a teaching record (python -m candere.teach) as the teacher; "
                        "the teaching run's config and steps are the defaults")
    return parser


def parse_config(argv: list[str] | None) -> tuple[RunConfig, argparse.Namespace]:
    """Parse the command line into a validated :class:`RunConfig` and the other options.

    Bad input exits with code 2 and one line on stderr (:class:`candere.cli.OneLineParser`).
    """
    parser = build_parser()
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
    apply_set_options(parser, values, args.set)
    try:
        config = RunConfig.from_dict(values)
        if config.teacher_record is not None:  # a record of another domain is refused here, with why
            from candere.domains import get_domain
            from candere.teachers.record import RecordedTeacher

            RecordedTeacher.load(config.teacher_record, get_domain(config.domain))
    except (ValueError, TypeError) as error:
        parser.error(str(error))
    if args.out is not None:
        try:
            check_output_file(args.out)
        except ValueError as error:
            parser.error(str(error))
    return config, args


def run_header(config: RunConfig, argv: list[str]) -> dict:
    """The first JSON line of a run's output: what produced the file.

    ``config``: every field of the resolved :class:`RunConfig` (``budget: null`` is
    unlimited); ``commit``: the git commit of the code (:func:`candere.provenance.source_commit`,
    ``+dirty`` when tracked files differ from it; ``null`` outside a git checkout);
    ``candere_version``; ``command``: the command line as typed.
    """
    from candere.provenance import UNKNOWN_COMMIT, source_commit

    commit = source_commit()
    return {"config": config.resolved().to_dict(),
            "commit": None if commit == UNKNOWN_COMMIT else commit,
            "candere_version": package_version(), "command": " ".join([PROG, shlex.join(argv)])}


def is_header(row: dict) -> bool:
    """Whether a parsed JSON line is a run header (:func:`run_header`), not a report."""
    return isinstance(row.get("config"), dict) and "env/steps" not in row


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


def _postfix(metrics: dict | None, budget: int | None) -> str:
    """``return 21.3, labels 330/1000`` (``return ?`` before the first evaluation)."""
    ret = (metrics or {}).get("eval/return_mean", math.nan)
    used = int((metrics or {}).get("feedback/used", 0))
    labels = f"{used}/{budget}" if budget is not None else f"{used}"
    return f"return {'?' if ret != ret else f'{ret:.1f}'}, labels {labels}"


def main(argv: list[str] | None = None) -> int:
    """Run one configuration; a header line, then one JSON line per evaluation window.
    Returns the exit code (0 done, 2 bad input)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    config, args = parse_config(argv)
    import torch
    from tqdm import tqdm

    from candere.run import Run
    from candere.teachers.expert import UntrustedExpertError

    torch.set_num_threads(args.threads)
    try:
        run = Run(config)
    except (UntrustedExpertError, FileNotFoundError) as error:
        return bad_input(PROG, str(error))
    budget = run.config.budget
    chunk = run.config.eval_every
    to_stdout = args.out is None
    with (nullcontext(sys.stdout) if to_stdout else open(args.out, "w", encoding="utf-8")) as out:
        bar = tqdm(total=config.steps, unit="step", disable=args.no_progress, file=sys.stderr,
                   dynamic_ncols=True, smoothing=PROGRESS_SMOOTHING, mininterval=0.2,
                   postfix=_postfix(None, budget))

        def write(row: dict) -> None:
            line = json.dumps(row)
            if to_stdout and not bar.disable:
                tqdm.write(line, file=out)  # clears and redraws the bar around the line
            else:
                out.write(line + "\n")
            out.flush()

        write(run_header(run.config, argv))
        while run.steps < config.steps:
            metrics = run.advance(min(chunk, config.steps - run.steps),
                                  on_step=lambda steps: bar.update(steps - bar.n))
            write(_clean(metrics))
            bar.set_postfix_str(_postfix(metrics, budget))
        bar.close()
    return 0


__all__ = ["EXIT_BAD_INPUT", "build_parser", "is_header", "main", "parse_config", "run_header"]
