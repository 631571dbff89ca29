"""``python -m analysis PATH [PATH ...] [--out DIR]``: every figure, the summary table and
the report from stored Ray Tune results. Exit code 2 (one line on stderr) if there are none."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from analysis.load import NoResultsError
from analysis.pipeline import Settings, claims_overview, run_analysis


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """The command line (see ``docs/analysis.md``)."""
    parser = argparse.ArgumentParser(
        prog="python -m analysis",
        description="Figures, summary table and report from stored Ray Tune results.")
    parser.add_argument("paths", nargs="+", help="experiment folders, storage roots or URIs "
                        "(s3://, gs://, file://)")
    parser.add_argument("--out", default="analysis_out", help="output folder (default: "
                        "analysis_out)")
    parser.add_argument("--smooth", type=int, default=1, help="rolling mean over this many "
                        "reports per seed before averaging (default 1 = off)")
    parser.add_argument("--stat", choices=("mean", "iqm"), default="mean",
                        help="figure line statistic (default mean)")
    parser.add_argument("--last-frac", type=float, default=0.1, help="final window: last "
                        "fraction of each seed's steps (default 0.1)")
    parser.add_argument("--alpha", type=float, default=0.05, help="test level (default 0.05)")
    parser.add_argument("--n-resamples", type=int, default=2000, help="bootstrap resamples")
    parser.add_argument("--seed", type=int, default=0, help="bootstrap seed")
    parser.add_argument("--formats", default="png,pdf", help="figure formats (default png,pdf)")
    return parser.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the analysis; returns the process exit code (0 ok, 2 no results)."""
    args = parse_args(argv)
    settings = Settings(smooth=args.smooth, stat=args.stat, last_frac=args.last_frac,
                        alpha=args.alpha, n_resamples=args.n_resamples, seed=args.seed,
                        formats=tuple(f for f in args.formats.split(",") if f))
    try:
        out = run_analysis(args.paths, args.out, settings)
    except NoResultsError as error:
        print(f"analysis: {error}", file=sys.stderr)
        return 2
    for warning in out["warnings"]:
        print(f"warning: {warning}", file=sys.stderr)
    print(f"report: {out['report']}")
    print(f"figures: {len(out['figures'])}; claims: {claims_overview(out['claims'])}; "
          f"summary cells agreeing with the paper: {int(out['summary']['agrees'].sum())}"
          f"/{int((out['summary']['ours'] != 'missing').sum())} compared")
    return 0


if __name__ == "__main__":
    sys.exit(main())
