"""The import rules of docs/package_map.md, read from the source (``tests/import_graph.py``):
no import circle, the layers between the stage folders, old paths only as shims.

Function-level imports count as imports; ``TYPE_CHECKING`` imports are checked and reported
apart (they never run, but a type checker still follows them). A shim (an old module path
kept one release, :mod:`candere._moved`) forwards by ``importlib`` and has no edges; no code
may import a shim.
"""

from __future__ import annotations

import importlib
import io
import pickletools
import subprocess
import sys
import tarfile
import warnings

import pytest

from tests.import_graph import (
    FUNCTION,
    PACKAGES,
    ROOT,
    TOP,
    TYPE_CHECKING,
    Edge,
    circles,
    describe,
    is_shim,
    modules,
    read_edges,
)

EDGES = read_edges()
MODULES = modules()
SHIMS = {name for name, path in MODULES.items() if is_shim(path)}

OLD_PATHS = {
    "candere.domains": ("candere.environments.domains", "get_domain"),
    "candere.cartpole_vector": ("candere.environments.cartpole_vector", "CartPoleEpisodes"),
    "candere.grid_observation": ("candere.environments.grid_observation", "FlatFullyObservableGrid"),
    "candere.noise": ("candere.feedback.noise", "SymmetricNoise"),
    "candere.buffer": ("candere.feedback.buffer", "FeedbackBuffer"),
    "candere.datasets": ("candere.feedback.datasets", "build_pretraining_dataset"),
    "candere.classifier": ("candere.filters.classifier", "FeedbackClassifier"),
    "candere.filter": ("candere.filters.noise_filter", "NoiseFilter"),
    "candere.classwise": ("candere.filters.classwise", "ClassWiseFilter"),
    "candere.posterior": ("candere.filters.posterior", "PosteriorFilter"),
    "candere.coteaching": ("candere.filters.coteaching", "CoTeachingFilter"),
    "candere.noise_estimate": ("candere.filters.noise_estimate", "NoiseRateEstimator"),
    "candere.run": ("candere.runs.run", "Run"),
    "candere.batched": ("candere.runs.batched", "BatchedRun"),
    "candere.run_cli": ("candere.runs.cli", "main"),
    "candere.evaluation": ("candere.runs.evaluation", "lockstep_returns"),
    "candere.tune.trial": ("candere.trials.configs", "complete_trial"),
    "candere.tune.batching": ("candere.trials.lanes", "LANES"),
}
"""Every old module path of the move: its new home and one name it must still give."""
SPLIT_NAMES = {
    ("candere.run", "run_generators"): "candere.seeding",
    ("candere.run", "reference_uncertainty"): "candere.feedback.noise_setup",
    ("candere.run", "build_noise_model"): "candere.feedback.noise_setup",
    ("candere.run", "build_learner"): "candere.learners.build",
    ("candere.run", "build_filter"): "candere.filters.build",
    ("candere.run", "filter_metrics"): "candere.filters.build",
    ("candere.evaluation", "Episodes"): "candere.environments.episodes",
    ("candere.evaluation", "make_episodes"): "candere.runs.evaluation",
    ("candere.batched", "LanesSelection"): "candere.filters.lanes",
    ("candere.tune.tracking", "loggers_from_args"): "candere.tune.loggers",
}
"""Names of an old module that moved to a module other than its main new home."""


def _inside(module: str, package: str) -> bool:
    return module == package or module.startswith(package + ".")


def _violations(source: str, forbidden: tuple[str, ...], kinds: set[str]) -> list[str]:
    return sorted(f"{e.path}:{e.line} ({e.kind}) imports {e.target}" for e in EDGES
                  if e.kind in kinds and _inside(e.source, source) and e.source not in SHIMS
                  and any(_inside(e.target, f) for f in forbidden))


# --- circles ---------------------------------------------------------------------------------


def test_the_reader_sees_the_packages_and_their_kinds_of_import():
    assert {"candere.runs.run", "candere.environments.domains", "analysis.load.results"} <= set(MODULES)
    assert {TOP, FUNCTION, TYPE_CHECKING} <= {e.kind for e in EDGES}
    assert "candere.run" in SHIMS and "candere.runs.run" not in SHIMS


def test_no_import_circle_among_the_imports_that_run():
    found = circles(EDGES, frozenset({TOP, FUNCTION}))
    assert not found, "import circles:\n" + "\n".join(describe(c, EDGES) for c in found)


def test_no_import_circle_through_type_checking_imports():
    """Reported apart: a circle that closes only under ``if TYPE_CHECKING:``."""
    found = circles(EDGES, frozenset({TOP, FUNCTION, TYPE_CHECKING}))
    assert not found, ("import circles through TYPE_CHECKING imports:\n"
                       + "\n".join(describe(c, EDGES) for c in found))


def test_the_circle_check_names_the_files_of_a_circle(tmp_path):
    from tests.import_graph import read_edges as read

    package = tmp_path / "candere"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "a.py").write_text("def f():\n    from candere.b import g\n")
    (package / "b.py").write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
                                  "    from candere import a\n")
    (package / "c.py").write_text("from . import b\n")
    edges = read(tmp_path, ("candere",))
    assert circles(edges) == []  # a -> b runs, b -> a is TYPE_CHECKING only
    assert circles(edges, frozenset({TOP, FUNCTION, TYPE_CHECKING})) == [["candere.a", "candere.b"]]
    (package / "b.py").write_text("import candere.a\n")
    edges = read(tmp_path, ("candere",))
    [circle] = circles(edges)
    text = describe(circle, edges)
    assert "candere/a.py <-> candere/b.py" in text and "candere/a.py:2 (function)" in text
    assert Edge("candere.c", "candere.b", TOP, "candere/c.py", 1) in edges


# --- layers ----------------------------------------------------------------------------------

ALL_KINDS = {TOP, FUNCTION, TYPE_CHECKING}


def test_the_analysis_imports_no_run_module():
    assert _violations("analysis", ("candere.runs",), ALL_KINDS) == []


def test_a_domain_knows_no_expert():
    """The environments stage names a feature expert by its name (``LearnerInput.feature_expert``);
    :func:`candere.teachers.features.learner_encoder` loads it."""
    assert _violations("candere.environments", ("candere.teachers", "candere.runs"), ALL_KINDS) == []


def test_a_learner_imports_no_filter_module():
    assert _violations("candere.learners", ("candere.filters",), ALL_KINDS) == []


def test_the_grids_and_the_analysis_import_nothing_from_the_ray_package():
    """Ray-free pieces that several layers read (trial configs, seed lanes) live in
    :mod:`candere.trials`, outside :mod:`candere.tune`."""
    found = (_violations("analysis", ("candere.tune",), ALL_KINDS)
             + _violations("tune_configs", ("candere.tune",), ALL_KINDS))
    assert found == []


STAGES = ("environments", "teachers", "feedback", "filters", "learners", "runs", "trials", "tune")
"""The stage folders of ``candere/`` in the order a label passes them (docs/package_map.md)."""
UPWARD = {("candere.filters.lanes", "candere.learners.stacked", TYPE_CHECKING):
          "the lanes' selection names the stacked classifier's type only"}
"""Imports against the stage order, each with its reason."""


def _stage(module: str) -> int | None:
    parts = module.split(".")
    return STAGES.index(parts[1]) if len(parts) > 2 and parts[1] in STAGES else None


def test_the_stages_import_down_the_flow_only():
    """A stage folder imports from the stages before it (and the shared root modules), never
    from a later one: the run drives the learner, not the other way round."""
    found = sorted(f"{e.path}:{e.line} ({e.kind}) imports {e.target}" for e in EDGES
                   if e.source not in SHIMS and _stage(e.source) is not None
                   and _stage(e.target) is not None and _stage(e.target) > _stage(e.source)
                   and (e.source, e.target, e.kind) not in UPWARD)
    assert found == []


def test_the_layer_check_sees_a_function_level_import():
    edge = Edge("candere.learners.x", "candere.filters.y", FUNCTION, "candere/learners/x.py", 3)
    EDGES.append(edge)
    try:
        assert _violations("candere.learners", ("candere.filters",), ALL_KINDS) == [
            "candere/learners/x.py:3 (function) imports candere.filters.y"]
    finally:
        EDGES.remove(edge)


# --- old paths -------------------------------------------------------------------------------


def test_no_code_imports_an_old_path():
    """Shims are for users' scripts and other branches; the package, the analysis, the grids,
    the tests and the benchmarks import the new paths (this file reaches the old ones only
    through ``importlib``)."""
    edges = read_edges(ROOT, (*PACKAGES, "tests", "bench"))
    found = sorted(f"{e.path}:{e.line} imports {e.target}" for e in edges
                   if e.target in SHIMS and e.source not in SHIMS)
    assert found == []


def test_every_old_path_is_a_shim():
    assert set(OLD_PATHS) <= SHIMS


@pytest.mark.parametrize("old", sorted(OLD_PATHS))
def test_an_old_path_still_imports_and_warns(old):
    new, name = OLD_PATHS[old]
    importlib.import_module(new)  # the new home loads quietly first
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        module = importlib.reload(importlib.import_module(old))
        value = getattr(module, name)
    assert value is getattr(importlib.import_module(new), name)
    assert any(issubclass(w.category, DeprecationWarning) and new in str(w.message) for w in caught)


@pytest.mark.parametrize(("old", "name"), sorted(SPLIT_NAMES))
def test_a_name_split_off_an_old_module_resolves_to_its_new_home(old, name):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        value = getattr(importlib.import_module(old), name)
    assert value is getattr(importlib.import_module(SPLIT_NAMES[old, name]), name)


def test_the_old_channel_names_resolve_from_the_feedback_package():
    import candere.feedback
    from candere.feedback.channel import FeedbackChannel

    with pytest.warns(DeprecationWarning, match="candere.feedback.channel.FeedbackChannel"):
        assert candere.feedback.FeedbackChannel is FeedbackChannel
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        candere.feedback.nothing  # noqa: B018


def test_the_stored_tune_state_names_only_modules_that_still_exist():
    """A stored experiment's ``tuner.pkl`` pickles candere classes by module path (its callbacks,
    searcher, trial names; ``params.pkl`` and ``run.pt`` name none): each must still be found."""
    archive = ROOT / "docs" / "results" / "raw" / "references-local.tar.gz"
    with tarfile.open(archive) as tar:
        member = next(m for m in tar.getmembers() if m.name.endswith("/tuner.pkl"))
        data = tar.extractfile(member).read()
    strings, named = [], set()
    for opcode, arg, _ in pickletools.genops(io.BytesIO(data)):
        if isinstance(arg, str):
            strings.append(arg)
        if opcode.name == "STACK_GLOBAL" and strings[-2].startswith("candere"):
            named.add((strings[-2], strings[-1]))
        if opcode.name == "GLOBAL" and arg.startswith("candere"):
            named.add(tuple(arg.split(" ")))
    assert {module for module, _ in named} >= {"candere.tune.results", "candere.tune.searcher"}
    for module, name in sorted(named):
        path = ROOT / (module.replace(".", "/") + ".py")
        assert path.exists() and module not in SHIMS, module
        assert f"def {name}" in path.read_text() or f"class {name}" in path.read_text(), (module, name)


def test_python_m_candere_run_stays_the_entry_point_without_a_warning():
    done = subprocess.run([sys.executable, "-W", "error::DeprecationWarning", "-m", "candere.run",
                           "--help"], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "python -m candere.run" in done.stdout


# --- analysis/ by stage ----------------------------------------------------------------------

ANALYSIS_STAGES = {
    "load": set(),
    "scores": {"load"},
    "claims": {"load", "scores"},
    "draw": {"load", "scores"},
    "report": {"load", "claims", "draw"},
    "studies": {"load", "scores", "claims", "report"},
}
"""Which stages of ``analysis/`` each stage may import (docs/package_map.md, "analysis/ by
stage"); ``analysis.studies.registry`` composes them all and the root modules run them."""


def test_the_analysis_stages_import_down_their_flow_only():
    found = []
    for e in EDGES:
        source, target = e.source.split("."), e.target.split(".")
        if source[0] != "analysis" or target[0] != "analysis" or len(source) < 3:
            continue
        stage, other = source[1], target[1]
        if stage not in ANALYSIS_STAGES or e.source == "analysis.studies.registry" or other == stage:
            continue
        if other not in ANALYSIS_STAGES[stage]:
            found.append(f"{e.path}:{e.line} ({e.kind}) {e.source} imports {e.target}")
    assert found == []


def test_only_the_draw_stage_imports_matplotlib():
    """Code that computes never draws: matplotlib is imported under ``analysis/draw/`` only."""
    import ast

    found = []
    for path in sorted((ROOT / "analysis").rglob("*.py")):
        if path.parent.name == "draw":
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            found += [f"{path.relative_to(ROOT)}:{node.lineno}" for n in names
                      if n.split(".")[0] == "matplotlib"]
    assert found == []
