"""The stored Tune experiments of ``docs/results/raw/`` stay resumable: every module path their
pickles name still exists (docs/orchestration.md, "Module paths that stored experiments name"),
and a packed search restores with its searcher's state, without running a trial."""

from __future__ import annotations

import ast
import io
import pickletools
import re
import tarfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RAW = ROOT / "docs" / "results" / "raw"
ORCHESTRATION = ROOT / "docs" / "orchestration.md"

STORED = {
    ("candere.tune.experiment", "trial_dirname"),
    ("candere.tune.progress", "ProgressLine"),
    ("candere.tune.results", "DedupJsonLoggerCallback"),
    ("candere.tune.searcher", "TrialListSearcher"),
    ("candere.tune.equal_budget", "EqualBudgetSearcher"),
    ("tune_configs.search_spaces", "Knob"),
}
"""``(module, name)`` of every package object that the packed archives' ``tuner.pkl`` and
``searcher-state-*.pkl`` files pickle by reference (``params.pkl`` and the checkpoints' ``run.pt``
name none)."""
PICKLED_BY_DESIGN = {("candere.tune.per_algorithm_asha", "PerAlgorithmASHA")}
"""Pickled into ``tuner.pkl`` by a run that no stored archive is yet (``search --scheduler asha``)."""
OURS = ("candere", "analysis", "tune_configs")
STRING_OPS = {"SHORT_BINUNICODE", "BINUNICODE", "BINUNICODE8", "UNICODE", "SHORT_BINSTRING",
              "BINSTRING", "STRING"}
SEARCH = RAW / "search-fig_all_plot-local-lunarlander30-seeds300-309-trials160.tar.gz"
"""The search to resume: the quickest to restore (24 finished trials of 160) and stopped with
trials under way, so its state is a real mid-search one."""


def pickled_globals(data: bytes) -> set[tuple[str, str]]:
    """``(module, name)`` of every global (class, function) that the pickle ``data`` names,
    read with :mod:`pickletools` (nothing is imported or built). ``STACK_GLOBAL`` takes the
    two strings pushed just before it, directly or from the memo."""
    memo: dict[int, str | None] = {}
    pushed: list[str | None] = []
    found = set()
    for opcode, arg, _ in pickletools.genops(io.BytesIO(data)):
        name = opcode.name
        if name in STRING_OPS:
            pushed.append(arg)
        elif name in {"BINGET", "LONG_BINGET", "GET"}:
            pushed.append(memo.get(int(arg)))
        elif name in {"BINPUT", "LONG_BINPUT", "PUT"}:
            memo[int(arg)] = pushed[-1] if pushed else None
        elif name == "MEMOIZE":
            memo[len(memo)] = pushed[-1] if pushed else None
        elif name == "STACK_GLOBAL":
            found.add((pushed[-2], pushed[-1]))
            pushed.append(None)
        elif name == "GLOBAL":
            module, _, attribute = arg.partition(" ")
            found.add((module, attribute))
            pushed.append(None)
        else:
            pushed.append(None)
    return found


def stored_names() -> dict[tuple[str, str], set[str]]:
    """``{(module, name): archives}`` for the package objects that the experiment-level pickles
    (``tuner.pkl``, ``searcher-state-*.pkl``) of every packed archive name."""
    named: dict[tuple[str, str], set[str]] = {}
    for archive in sorted(RAW.glob("*.tar.gz")):
        with tarfile.open(archive) as tar:
            for member in tar:
                if member.isfile() and member.name.count("/") == 1 and member.name.endswith(".pkl"):
                    for module, name in pickled_globals(tar.extractfile(member).read()):
                        if module.split(".")[0] in OURS:
                            named.setdefault((module, name), set()).add(archive.name)
    return named


def test_the_pickle_reader_finds_globals_through_the_memo():
    import pickle

    from tune_configs.search_spaces import Knob

    knob = Knob("lr", "log", 1e-4, 1e-2)
    data = pickle.dumps({"a": knob, "b": [knob, Knob("x", "uniform", 0, 1)], "f": pickled_globals},
                        protocol=4)
    assert {("tune_configs.search_spaces", "Knob"), (__name__, "pickled_globals")} <= pickled_globals(data)
    assert pickled_globals(pickle.dumps(Path("x"), protocol=0)) >= {("pathlib", "PosixPath")}


@pytest.mark.integration
def test_the_stored_experiments_name_exactly_the_listed_modules():
    """A new pickled class (or a renamed one) shows here: add it to :data:`STORED` and to
    docs/orchestration.md, and keep its module path from then on."""
    named = stored_names()
    assert set(named) == STORED, sorted(set(named) ^ STORED)
    assert any(a.startswith("search-") for a in named["tune_configs.search_spaces", "Knob"])


@pytest.mark.parametrize(("module", "name"), sorted(STORED | PICKLED_BY_DESIGN))
def test_a_module_that_a_stored_experiment_names_is_still_there(module, name):
    path = ROOT / (module.replace(".", "/") + ".py")
    assert path.is_file(), f"{module} is named by stored pickles: keep its path"
    defined = {node.name for node in ast.parse(path.read_text()).body
               if isinstance(node, (ast.ClassDef, ast.FunctionDef))}
    assert name in defined, f"{module}.{name} is named by stored pickles"


def test_the_docs_list_the_modules_that_stored_experiments_name():
    text = ORCHESTRATION.read_text()
    section = text[text.index("### Module paths that stored experiments name"):]
    section = section[:section.index("\n#", 1)]
    listed = set(re.findall(r"`((?:candere|tune_configs)\.[\w.]+)\.(\w+)`", section))
    assert listed == STORED | PICKLED_BY_DESIGN


@pytest.mark.integration
def test_a_packed_search_restores_with_its_searchers_state(tmp_path):
    """Unpacked as docs/orchestration.md says, the search restores (``Tuner.restore`` unpickles
    ``tuner.pkl`` and every trial of the experiment state) and its stored searcher loads its
    newest state as Tune does on a resume. No trial runs and Ray is not started."""
    tune = pytest.importorskip("ray.tune")
    from candere.tune.equal_budget import EqualBudgetSearcher
    from candere.tune.trainable import CandereTrainable

    with tarfile.open(SEARCH) as tar:
        tar.extractall(tmp_path, filter="data")
    [path] = list(tmp_path.iterdir())
    assert tune.Tuner.can_restore(str(path))
    tuner = tune.Tuner.restore(str(path), tune.with_resources(CandereTrainable, {"cpu": 1}),
                               resume_unfinished=True, resume_errored=True)
    searcher = tuner._local_tuner._tune_config.search_alg  # what fit() would resume with
    assert isinstance(searcher, EqualBudgetSearcher)
    assert sum(searcher.handed_out.values()) == 0  # tuner.pkl holds the searcher as started
    searcher.restore_from_dir(str(path))
    handed_out = searcher.handed_out
    assert set(handed_out) == set(searcher.algorithms)
    assert max(handed_out.values()) - min(handed_out.values()) <= 1  # equal budget, give or take one
    assert sum(handed_out.values()) == len(searcher.owner) >= 24
    trial_ids = {p.name.split("_")[0] for p in path.iterdir() if p.is_dir() and not p.name.startswith(".")}
    assert trial_ids <= set(searcher.owner)
    for algorithm, search in searcher.searches.items():
        assert len(search._ot_study.trials) == handed_out[algorithm]
