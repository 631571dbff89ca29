"""Pack an experiment folder into one small archive that a later machine can resume from.

    python -m candere.tune.pack results/paper_figures-local paper_figures-local.tar.gz

The archive holds Tune's own files (experiment state, searcher state, ``tuner.pkl``) and
every trial folder's ``params.json`` / ``params.pkl`` / ``result.json``, so ``python -m
analysis`` reads it unpacked exactly as the original, and rerunning the grid's command on
the unpacked folder resumes the experiment. Checkpoints are what make a folder large (a
DoorKey trial keeps about 70 MB); the archive keeps only the ones a resume needs: the
newest checkpoint of each trial that has not run every planned step. A finished trial is
never restarted by a resume, so its checkpoints are dropped.

Unpack with ``tar -xzf ARCHIVE -C <storage root>`` (the archive's top folder is the
experiment's name). No Ray here.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import tarfile
from pathlib import Path

from candere.tune.trial import DONE

CHECKPOINT = re.compile(r"checkpoint_(\d+)$")


def trial_finished(trial_dir: Path) -> bool:
    """Whether the last valid line of ``trial_dir/result.json`` says the trial ran every
    planned step (the trainable's ``done`` flag); ``False`` without a result."""
    path = trial_dir / "result.json"
    if not path.is_file():
        return False
    last = None
    for line in path.read_text().splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(row, dict):
            last = row
    return bool(last) and last.get(DONE) is True


def kept_checkpoints(trial_dir: Path) -> list[Path]:
    """The checkpoint folders of ``trial_dir`` a resume needs: none for a finished trial,
    the newest for any other."""
    if trial_finished(trial_dir):
        return []
    found = sorted((int(m.group(1)), p) for p in trial_dir.iterdir()
                   if p.is_dir() and (m := CHECKPOINT.match(p.name)))
    return [found[-1][1]] if found else []


def archive_members(experiment: Path) -> list[Path]:
    """Every file of ``experiment`` that goes into the archive, sorted (see the module
    docstring)."""
    out = []
    for path in sorted(experiment.iterdir()):
        if path.is_file():
            out.append(path)
        elif path.is_dir() and not path.name.startswith("."):
            keep = set(kept_checkpoints(path))
            for inner in sorted(path.iterdir()):
                if inner.is_file():
                    out.append(inner)
                elif inner in keep:
                    out.extend(sorted(p for p in inner.rglob("*") if p.is_file()))
    return out


def pack_experiment(experiment: str | Path, archive: str | Path) -> dict[str, int]:
    """Write ``archive`` (gzip tar) from the experiment folder ``experiment``.

    Returns ``{"trials", "finished", "checkpoints", "files", "bytes"}``: trial folders,
    finished trials, checkpoints kept, files written and the archive's size in bytes."""
    experiment = Path(experiment)
    if not (experiment.is_dir() and any(experiment.glob("experiment_state-*.json"))):
        raise ValueError(f"{experiment}: not a Tune experiment folder (no experiment_state-*.json)")
    trials = [p for p in experiment.iterdir() if p.is_dir() and (p / "params.json").is_file()]
    members = archive_members(experiment)
    with tarfile.open(archive, "w:gz") as tar:
        for path in members:
            tar.add(path, arcname=str(Path(experiment.name) / path.relative_to(experiment)),
                    recursive=False)
    return {
        "trials": len(trials),
        "finished": sum(trial_finished(t) for t in trials),
        "checkpoints": sum(len(kept_checkpoints(t)) for t in trials),
        "files": len(members),
        "bytes": Path(archive).stat().st_size,
    }


def main(argv: list[str] | None = None) -> int:
    """Command line: ``python -m candere.tune.pack EXPERIMENT ARCHIVE``."""
    parser = argparse.ArgumentParser(prog="python -m candere.tune.pack",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("experiment", help="an experiment folder (<storage>/<grid>-<preset>)")
    parser.add_argument("archive", help="the .tar.gz to write")
    args = parser.parse_args(argv)
    try:
        counts = pack_experiment(args.experiment, args.archive)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(f"{args.archive}: {counts['trials']} trials ({counts['finished']} finished), "
          f"{counts['checkpoints']} checkpoints kept, {counts['files']} files, "
          f"{counts['bytes'] / 1e6:.1f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
