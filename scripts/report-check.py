"""Checks a run's report.html in a real headless browser (Debian's chromium, driven by
playwright) against the run's own files: no console errors and no network; the success
table and chart, the per-task table, the failure groups, the gallery and the changed chains
as results.json and chains.jsonl say; readable on a phone-sized screen. Writes a screenshot.

    python scripts/report-check.py RUN_DIR [--baseline BASE_DIR] [--screenshot PNG]
"""

import argparse
import json
import os
import shutil
import sys
from pathlib import Path

from playwright.sync_api import sync_playwright


def load_chains(d: Path):
    return [json.loads(line) for line in (d / "chains.jsonl").read_text().splitlines() if line]


def failed(chains):
    return [c for c in chains if c["completed"] < len(c["tasks"])]


def check(run, baseline, screenshot, max_animations):
    results = json.loads((run / "results.json").read_text())
    chains = load_chains(run)
    problems = []

    def expect(ok, what):
        if not ok:
            problems.append(what)

    browser_path = shutil.which("chromium") or shutil.which("chromium-browser")
    if not browser_path:
        sys.exit("report-check: no chromium on PATH (scripts/setup.sh --browser installs it)")
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=browser_path, args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 1200, "height": 900})
        console, requests = [], []
        page.on("console", lambda m: console.append(f"{m.type}: {m.text}") if m.type in ("error", "warning") else None)
        page.on("pageerror", lambda e: console.append(f"page error: {e}"))
        page.on("request", lambda r: requests.append(r.url))
        url = (run / "report.html").resolve().as_uri()
        page.goto(url, wait_until="load")
        page.wait_for_function("Array.from(document.images).every(i => i.complete)")

        expect(not console, f"console messages: {console}")
        outside = [u for u in requests if not (u.startswith("data:") or u == url)]
        expect(not outside, f"the page fetched {outside}")

        # The headline and success@1..5, table and chart.
        avg = float(page.get_attribute("#avg-len", "data-avg-len"))
        expect(avg == results["avg_len"], f"avg len {avg} vs results.json {results['avg_len']}")
        bars = page.query_selector_all("svg.chart rect.bar")
        expect(len(bars) == 5, f"{len(bars)} bars in the chart")
        heights = []
        for k, bar in enumerate(bars):
            rate = float(bar.get_attribute("data-rate"))
            expect(rate == results["success_rate"][k], f"bar {k + 1}: {rate} vs {results['success_rate'][k]}")
            cell = page.get_attribute(f'#success td[data-k="{k + 1}"]', "data-rate")
            expect(float(cell) == results["success_rate"][k], f"success@{k + 1} cell {cell}")
            heights.append(float(bar.bounding_box()["height"]))
        # Drawn in proportion: each bar's height over its rate is the same (a 100% bar's).
        top = max(results["success_rate"])
        full = max(heights) / top if top > 0 else 0.0
        for k, h in enumerate(heights):
            expect(abs(h - full * results["success_rate"][k]) < 1.0, f"bar {k + 1} drawn {h:.1f} px high")

        # Per task: every task of results.json once, with its counts, the worst rate first.
        rows = page.query_selector_all("#tasks tr.task")
        shown = {r.get_attribute("data-task"): (int(r.get_attribute("data-success")), int(r.get_attribute("data-attempts"))) for r in rows}
        want = {t: (v["success"], v["attempts"]) for t, v in results["per_task"].items()}
        expect(shown == want, f"per-task table {shown} vs results.json {want}")
        rates = [s / max(a, 1) for s, a in (shown[r.get_attribute("data-task")] for r in rows)]
        expect(rates == sorted(rates), f"per-task rows not sorted by rate: {rates}")

        # Failure groups: each failed task's groups add up to its failures in chains.jsonl.
        fails = failed(chains)
        by_task = {}
        for c in fails:
            t = c["tasks"][c["completed"]]
            by_task[t] = by_task.get(t, 0) + 1
        for t, n in by_task.items():
            counts = page.eval_on_selector_all(f'table.reasons[data-task="{t}"] tr.reason', "rs => rs.map(r => +r.dataset.count)")
            expect(sum(counts) == n, f"{t}: groups add up to {sum(counts)}, chains.jsonl has {n} failures")
        tables = page.eval_on_selector_all("table.reasons", "ts => ts.map(t => t.dataset.task)")
        expect(sorted(tables) == sorted(by_task), f"failure tables {tables} vs {sorted(by_task)}")

        # The gallery: the first recorded failed chains, each animation loaded.
        recorded = [c["index"] for c in fails if (run / "recordings" / f"chain_{c['index']:04d}.mcap").is_file()]
        want_gallery = sorted(recorded)[:max_animations]
        figures = page.query_selector_all("#gallery figure")
        got = [int(f.get_attribute("data-chain")) for f in figures]
        expect(got == want_gallery, f"gallery chains {got} vs recorded failures {want_gallery}")
        for f in figures:
            img = f.query_selector("img")
            size = img.evaluate("i => [i.naturalWidth, i.naturalHeight]")
            expect(size[0] > 0 and size[1] > 0, f"chain {f.get_attribute('data-chain')}: the animation did not load")
            text = f.inner_text()
            c = int(f.get_attribute("data-chain"))
            expect(f"chain_{c:04d}.mcap" in text and "replay --verify" in text and "--from" in text, f"chain {c}: no replay commands")
            task = next(x for x in chains if x["index"] == c)
            expect(f.get_attribute("data-task") == task["tasks"][task["completed"]], f"chain {c}: wrong task")

        # Against the baseline: the chains whose outcome changed.
        if baseline is not None:
            before = {c["index"]: c for c in load_chains(baseline)}
            changed = [c["index"] for c in chains if c["index"] in before and before[c["index"]]["tasks"] == c["tasks"] and before[c["index"]]["completed"] != c["completed"]]
            n = int(page.get_attribute("#changed-summary", "data-changed"))
            expect(n == len(changed), f"{n} changed chains on the page, {len(changed)} in the files")
            rows = page.eval_on_selector_all("#changed tr[data-chain]", "rs => rs.map(r => +r.dataset.chain)")
            expect(rows == changed, f"changed rows {rows} vs {changed}")

        if screenshot is not None:
            page.screenshot(path=str(screenshot), full_page=False)

        # A phone: nothing wider than the screen but the scrollable tables and commands.
        phone = browser.new_page(viewport={"width": 390, "height": 844})
        phone.goto(url, wait_until="load")
        width = phone.evaluate("document.documentElement.scrollWidth")
        expect(width <= 390, f"on a 390 px screen the page is {width} px wide")
        phone.emulate_media(media="print")
        expect(phone.evaluate("document.querySelectorAll('#tasks tr.task').length") == len(want), "print view lost the task table")
        browser.close()
    return problems


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--baseline", type=Path)
    ap.add_argument("--screenshot", type=Path)
    ap.add_argument("--max-animations", type=int, default=10)
    a = ap.parse_args()
    problems = check(a.run, a.baseline, a.screenshot, a.max_animations)
    for p in problems:
        print(f"report-check: {p}", file=sys.stderr)
    if problems:
        sys.exit(1)
    print(f"report-check: {a.run / 'report.html'} matches the run's files")


if __name__ == "__main__":
    main()
