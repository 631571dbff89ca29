"""Summaries of ``python -m candere.runs`` JSON-line logs, checked against hand arithmetic."""

from __future__ import annotations

import json

import numpy as np
import pytest

from analysis.studies.run_logs import main, read_run_log_with_header, summarise


def _write(path, returns, pure=None):
    lines = []
    for i, value in enumerate(returns):
        row = {"env/steps": 1000 * (i + 1), "eval/return_mean": value}
        if pure is not None:
            row["filter/pure_ratio"] = pure[i]
        lines.append(json.dumps(row))
    path.write_text("\n".join(lines) + "\n")


def test_groups_seeds_and_computes_final_area_and_phases(tmp_path):
    # Ten reports: final = last 10% = the last report; phases = first / last 3 reports.
    _write(tmp_path / "cond_a_s0.jsonl", [10.0] * 9 + [100.0], pure=[0.5] * 3 + [0.7] * 4 + [0.9] * 3)
    _write(tmp_path / "cond_a_s1.jsonl", [20.0] * 9 + [300.0], pure=[0.7] * 10)
    _write(tmp_path / "cond_b_s0.jsonl", [1.0] * 10)
    table = summarise(sorted(tmp_path.glob("*.jsonl")))
    a = table.set_index("condition").loc["cond_a"]
    assert a["seeds"] == 2 and a["final_per_seed"] == "100 / 300"
    assert a["final_mean"] == pytest.approx(200.0)
    assert a["area_mean"] == pytest.approx(((90 + 100) / 10 + (180 + 300) / 10) / 2)
    assert a["pure_ratio_early"] == pytest.approx((0.5 + 0.7) / 2)
    assert a["pure_ratio_late"] == pytest.approx((0.9 + 0.7) / 2)
    assert np.isnan(table.set_index("condition").loc["cond_b", "pure_ratio_early"])


def test_badly_named_or_empty_logs_exit_2(tmp_path, capsys):
    (tmp_path / "noseed.jsonl").write_text('{"env/steps": 1, "eval/return_mean": 1}\n')
    assert main([str(tmp_path / "noseed.jsonl")]) == 2
    assert "expected a name <condition>_s<seed>.jsonl" in capsys.readouterr().err
    (tmp_path / "x_s0.jsonl").write_text("")
    assert main([str(tmp_path / "x_s0.jsonl")]) == 2
    assert "no report lines" in capsys.readouterr().err


def test_header_line_is_read_apart_and_gives_the_seed(tmp_path, capsys):
    header = {"config": {"domain": "cartpole", "seed": 4, "steps": 2000}, "commit": None,
              "candere_version": "0.1.0", "command": "python -m candere.runs --seed 4"}
    reports = [{"env/steps": 1000, "eval/return_mean": 10.0},
               {"env/steps": 2000, "eval/return_mean": 30.0}]
    named = tmp_path / "mixed_s0.jsonl"
    named.write_text("\n".join(json.dumps(r) for r in [header, *reports]) + "\n")
    header_read, frame = read_run_log_with_header(named)
    assert header_read == header and list(frame["env/steps"]) == [1000, 2000]
    unnamed = tmp_path / "run.jsonl"  # no _s<seed> in the name: the header's seed is used
    unnamed.write_text(named.read_text())
    table = summarise([named, unnamed]).set_index("condition")
    assert table.loc["mixed", "final_per_seed"] == "30" and table.loc["run", "seeds"] == 1
    assert main([str(unnamed)]) == 0 and "| run | 1 | 30 |" in capsys.readouterr().out
    (tmp_path / "only_s0.jsonl").write_text(json.dumps(header) + "\n")
    assert main([str(tmp_path / "only_s0.jsonl")]) == 2
    assert "no report lines" in capsys.readouterr().err
