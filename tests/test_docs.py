"""The README and docs describe the package and its results, not how they were made: no
round of work, clock time or one machine's folders; every relative link leads to a file; the
reproduction's claims table says what the committed results say."""

from __future__ import annotations

import csv
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PAGES = sorted([ROOT / "README.md", ROOT / "CHANGELOG.md", *(ROOT / "docs").rglob("*.md")])

FORBIDDEN = {
    "a round of work ('session 5')": re.compile(r"\bsession[- ]\d", re.I),
    "a machine-local absolute path": re.compile(r"(?<![\w.:/])/(?:root|work|tmp|home)/"),
    "a clock time": re.compile(r"\b\d{1,2}:\d\d(?::\d\d)?(?:\s*-\s*\d{1,2}:\d\d)? ?UTC\b"),
    "the state of a shared machine": re.compile(r"machine (?:is|was) shared", re.I),
}


def relative(path: Path) -> str:
    return str(path.relative_to(ROOT))


@pytest.mark.parametrize("page", PAGES, ids=relative)
def test_pages_carry_no_history_of_how_they_were_made(page):
    text = page.read_text(encoding="utf-8")
    found = [f"{relative(page)}:{text.count(chr(10), 0, m.start()) + 1}: {what}: {m.group(0)!r}"
             for what, pattern in FORBIDDEN.items() for m in pattern.finditer(text)]
    assert not found, "\n".join(found)


def test_the_patterns_catch_what_they_are_for():
    caught = ["Session 6 ran it", "session-5 results", "--out /tmp/figures", "in /work/results",
              "`/root/candere_results`", "05:30-06:48 UTC", "at 02:12 UTC", "the machine is shared"]
    passed = ["s3://BUCKET/candere", "https://download.pytorch.org/whl/cpu", "results/fig_exp1-local/",
              "a shared NFS path", "1 h 18 min", "[00:41<01:25, 78.4step/s]", "--sessions 3"]
    for text in caught:
        assert any(p.search(text) for p in FORBIDDEN.values()), text
    for text in passed:
        assert not any(p.search(text) for p in FORBIDDEN.values()), text


LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")


@pytest.mark.parametrize("page", PAGES, ids=relative)
def test_every_relative_link_leads_to_a_file(page):
    text = page.read_text(encoding="utf-8")
    broken = [target for target in LINK.findall(text)
              if "://" not in target and not (page.parent / target).exists()]
    assert not broken, f"{relative(page)}: {broken}"


def test_no_page_names_a_file_that_is_gone():
    named = re.compile(r"(?:docs/[\w/.-]+\.(?:md|csv|png|tar\.gz)|CHANGELOG\.md)")
    missing = {(relative(page), name) for page in PAGES
               for name in named.findall(page.read_text(encoding="utf-8"))
               if "*" not in name and not (ROOT / name).exists()}
    assert not missing, sorted(missing)


def test_the_claims_table_says_what_claims_csv_says():
    text = (ROOT / "docs" / "reproduction.md").read_text(encoding="utf-8")
    table = {m.group(1): m.group(2) for m in re.finditer(
        r"^\| (\w+) \|.*\| \S+ (supported|contradicted|inconclusive|missing) \| \[fig", text, re.M)}
    claims = {row["id"]: row["status"] for row in
              csv.DictReader((ROOT / "docs/results/claims.csv").open(encoding="utf-8"))}
    assert table == claims
