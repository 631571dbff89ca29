"""``analysis.report.compare``: claims, tab:summary cells and finals of two analysis outputs, old
beside new, with hand-computed means."""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from analysis.report.compare import claim_changes, final_changes, main, status_counts

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"


def finals(rows):
    return pd.DataFrame(rows, columns=["domain", "algorithm", "noise", "budget", "pretrain_size",
                                       "pretrain_noise", "seed", "final"])


def test_claim_changes_and_counts():
    old = pd.DataFrame({"id": ["a", "b", "c"], "source": ["f1", "f1", "f2"],
                        "status": ["supported", "missing", "inconclusive"]})
    new = pd.DataFrame({"id": ["a", "b", "d"], "source": ["f1", "f1", "f3"],
                        "status": ["supported", "contradicted", "missing"]})
    changes = claim_changes(old, new).set_index("id")
    assert not changes.loc["a", "changed"]
    assert (changes.loc["b", "old"], changes.loc["b", "new"]) == ("missing", "contradicted")
    assert (changes.loc["c", "new"], changes.loc["d", "old"]) == ("absent", "absent")
    assert changes["changed"].sum() == 3
    assert status_counts(new) == {"supported": 1, "contradicted": 1, "inconclusive": 0, "missing": 1}


def test_final_changes_means_counts_and_unlimited_budget():
    old = finals([["cartpole", "deep_coach", 0.4, 1000, 0, 0.0, 0, 100.0],
                  ["cartpole", "deep_coach", 0.4, 1000, 0, 0.0, 1, 200.0],
                  ["cartpole", "deep_coach", 0.4, None, 0, 0.0, 0, 50.0]])
    new = finals([["cartpole", "deep_coach", 0.4, 1000, 0, 0.0, s, v]
                  for s, v in enumerate([100.0, 200.0, 600.0, 300.0])]
                 + [["doorkey", "deep_coach", 0.4, 500, 0, 0.0, 0, 0.5]])
    table = final_changes(old, new).set_index(["domain", "budget"])
    limited = table.loc[("cartpole", 1000)]
    assert (limited["old_mean"], limited["old_n"]) == (150.0, 2)
    assert (limited["new_mean"], limited["new_n"], limited["delta"]) == (300.0, 4, 150.0)
    unlimited = table.loc[("cartpole", math.inf)]
    assert (unlimited["old_mean"], unlimited["new_n"]) == (50.0, 0) and math.isnan(unlimited["delta"])
    assert table.loc[("doorkey", 500), "old_n"] == 0


def test_same_folder_changes_nothing_and_missing_files_are_reported(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    for name in ("claims.csv", "summary_tests.csv"):  # any analysis output's: same on both sides
        (out / name).write_text((RESULTS / name).read_text())
    finals([["cartpole", "candere_coach", 0.3, 1000, 30, 0.0, s, v]
            for s, v in enumerate([600.0, 700.0, 800.0])]).to_csv(out / "final_returns.csv", index=False)
    assert main([str(out), str(out), "--out", str(tmp_path / "c.md")]) == 0
    page = (tmp_path / "c.md").read_text()
    assert "## Claims whose status changed (0 of" in page
    assert "| cartpole | candere_coach | 0.3 | 1000 | 30 | 0 | 700 (3) | 700 (3) | 0 |" in page
    assert main([str(tmp_path), str(out)]) == 2
    assert "claims.csv: missing" in capsys.readouterr().err
