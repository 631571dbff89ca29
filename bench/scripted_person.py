"""A scripted 'person' teaching through the real page: the expert's keys, with deliberate mistakes.

    python bench/scripted_person.py --out teaching/scripted --mistakes 0.2 --labels 500 \\
        [--speed 5] [--seed 0] [--screenshot docs/images/human_teacher.png] [-- TEACH OPTIONS]

Starts ``python -m candere.teach`` as a user would (a subprocess; its address read from what it
prints), opens the page in Debian's chromium (Playwright, headless), presses space to start,
and then at every new step shown reads the step's state from the page, asks the domain's
expert which action it would take, and presses ArrowUp (+1) if the agent's action is the
expert's, else ArrowDown (-1) — except that with probability ``--mistakes`` (from a generator
seeded with ``--seed``) it presses the other key. After ``--labels`` accepted labels it takes a
screenshot, reads the page's numbers, stops the server with Ctrl-C (SIGINT), replays the
record with ``python -m candere.runs --teacher-record`` and prints a Markdown summary: the chosen
mistake share, the share of mistakes actually pressed, the noise rate the page measured, and
whether the replay reproduced the teaching run's reports.
"""

from __future__ import annotations

import argparse
import json
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from candere.metrics import without_time

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def main(argv: list[str] | None = None) -> int:
    """Teach, stop, replay; print the summary. Returns the exit code."""
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, required=True, help="record directory (new)")
    parser.add_argument("--mistakes", type=float, default=0.2, help="share of deliberately wrong keys")
    parser.add_argument("--labels", type=int, default=500, help="labels to give")
    parser.add_argument("--speed", type=float, default=5.0, help="steps per second on the page")
    parser.add_argument("--seed", type=int, default=0, help="seed of the mistakes")
    parser.add_argument("--screenshot", type=Path, default=None)
    parser.add_argument("teach", nargs="*", help="more options of python -m candere.teach (after --)")
    args = parser.parse_args(argv)

    from playwright.sync_api import sync_playwright

    from candere.teachers import Teacher

    command = [sys.executable, "-m", "candere.teach", "--port", "0", "--out", str(args.out),
               "--speed", str(args.speed), *args.teach]
    print("$", " ".join(command), file=sys.stderr, flush=True)
    server = subprocess.Popen(command, stdout=subprocess.PIPE, text=True)
    line = server.stdout.readline()
    print(line.strip(), file=sys.stderr, flush=True)
    url = re.search(r"open (http://\S+/)", line).group(1)
    rng = np.random.default_rng(args.seed)
    expert, pressed, intended = None, 0, {}
    started = time.time()
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_FLAGS)
        page = browser.new_page(viewport={"width": 1040, "height": 560})
        page.goto(url)
        page.wait_for_function("state !== null && state.step !== null")
        expert = Teacher.load(page.evaluate("state.domain"))
        page.keyboard.press(" ")
        last = -1
        while pressed < args.labels:
            page.wait_for_function(f"state.step > {last} && !state.paused", timeout=120_000)
            state = page.evaluate("state")
            last = state["step"]
            if not state["accepting"]:
                break
            expert_action = int(expert.act(np.asarray(state["obs"], dtype=np.float32)))
            right = 1 if state["action"] == expert_action else -1
            wrong = bool(rng.random() < args.mistakes)
            label = -right if wrong else right
            page.evaluate("document.getElementById('message').textContent = ''")
            page.keyboard.press("ArrowUp" if label > 0 else "ArrowDown")
            intended[last] = (label, wrong)
            answered = (f"document.getElementById('flash').textContent.endsWith('step {last}') "
                        "|| document.getElementById('message').textContent !== ''")
            try:
                page.wait_for_function(answered, timeout=10_000)
            except Exception:  # counted from the record below
                pass
            pressed = int(page.evaluate("state.labels"))
        page.keyboard.press(" ")  # pause before reading the page's numbers
        page.wait_for_function("state.paused")
        time.sleep(0.3)
        if args.screenshot is not None:
            args.screenshot.parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(args.screenshot))
        shown = {key: page.text_content(f"#k_{key}") for key in
                 ("step", "labels", "agree", "noise", "est", "budget", "return", "eval", "updates")}
        browser.close()
    elapsed = time.time() - started
    server.send_signal(signal.SIGINT)
    out, _ = server.communicate(timeout=300)
    print(out, file=sys.stderr)

    events = [json.loads(line) for line in (args.out / "events.jsonl").read_text().splitlines()]
    measured = float(np.mean([e["label"] != e["expert_label"] for e in events]))
    # A press counts for the step the script judged only if the record holds that step with that
    # label; a press that landed on a later step (the page moved on in between) is a race.
    matched = [intended[e["step"]] for e in events if intended.get(e["step"], (None,))[0] == e["label"]]
    raced = len(events) - len(matched)
    intended_wrong = sum(wrong for _, wrong in matched)
    refused = len(intended) - len(events)
    replay_out = args.out.parent / f"{args.out.name}-replay.jsonl"
    subprocess.run([sys.executable, "-m", "candere.runs", "--teacher-record", str(args.out),
                    "--no-progress", "--out", str(replay_out)], check=True)
    taught = [json.loads(line) for line in (args.out / "reports.jsonl").read_text().splitlines()]
    replayed = [json.loads(line) for line in replay_out.read_text().splitlines()]
    replayed = [without_time(report) for report in replayed]
    for report in replayed:
        report.pop("feedback/record_mismatches")
    for report in taught:
        report.pop("feedback/record_mismatches")
    print(f"| chosen mistake share | {args.mistakes:.1%} |\n|---|---|\n"
          f"| keys pressed / labels recorded | {len(intended)} / {len(events)} |\n"
          f"| presses refused (the step had passed) / landed on another step | {refused} / {raced} |\n"
          f"| deliberate mistakes among the recorded labels | {intended_wrong} of {len(matched)} "
          f"({intended_wrong / max(len(matched), 1):.1%}) |\n"
          f"| page: labels / agreement / measured noise rate | {shown['labels']} / {shown['agree']} / "
          f"{shown['noise']} |\n"
          f"| record: labels disagreeing with the expert | {measured:.1%} of {len(events)} |\n"
          f"| page: filter's estimated noise rate | {shown['est']} |\n"
          f"| page: step, budget used, episode return, last eval return, updates | {shown['step']}, "
          f"{shown['budget']}, {shown['return']}, {shown['eval']}, {shown['updates']} |\n"
          f"| wall clock of the teaching | {elapsed:.0f} s |\n"
          f"| replay reproduces the {len(taught)} reports | {replayed == taught} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
