"""What a budget costs: wall time and peak memory of ``theorem-check run --budget B``.

For each budget, the whole run (every claim, or ``--claims``) as a user starts it, in a fresh
process with the engine and workers given (default ``--engine joblib --workers 2``), best of
``--repeats`` wall times; the peak memory is the largest resident size of the whole process
tree (the command and its worker processes), sampled every 0.2 s from ``/proc`` (Linux). The
per-claim and per-family seconds are the trials' own (CPU seconds of the trial, summed), read
from the run's ``--json`` output, so they add up across workers. Prints a Markdown report: one
row per budget, the families by seconds and the ten slowest claims.

``--baseline DIR`` also runs each budget on the code in ``DIR`` (a checkout of an earlier
commit, e.g. ``git worktree add /tmp/before <commit>``: run with ``PYTHONPATH=DIR`` from
``DIR``), alternating with the current code repeat by repeat (the two share whatever load
the machine has), and reports both with their ratio, per budget, family and claim.

    python -m benchmarks.claims --budgets quick standard --repeats 2 > docs/budgets.md
    python -m benchmarks.claims --budgets quick --baseline /tmp/before
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time

BUDGETS = ("quick", "standard", "thorough")


def _tree(pid):
    """``pid`` and its descendants, from ``/proc/*/task/*/children``."""
    found, queue = [], [pid]
    while queue:
        current = queue.pop()
        found.append(current)
        try:
            for task in os.listdir(f"/proc/{current}/task"):
                with open(f"/proc/{current}/task/{task}/children") as fh:
                    queue.extend(int(child) for child in fh.read().split())
        except OSError:
            continue
    return found


def _rss_bytes(pid):
    try:
        with open(f"/proc/{pid}/status") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


class _PeakMemory:
    """Samples the resident size of a process tree until stopped; ``peak`` in bytes."""

    def __init__(self, pid, every=0.2):
        self.pid, self.every, self.peak = pid, every, 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        while not self._stop.is_set():
            self.peak = max(self.peak, sum(_rss_bytes(p) for p in _tree(self.pid)))
            self._stop.wait(self.every)

    def stop(self):
        self._stop.set()
        self._thread.join()
        return self.peak


def run_budget(budget, *, claims, engine, workers, seed, source=None):
    """One ``theorem-check run`` of ``budget`` (on the code in ``source`` if given):
    ``(wall seconds, peak bytes, document)``."""
    env, cwd = None, None
    if source is not None:
        env, cwd = {**os.environ, "PYTHONPATH": os.path.abspath(source)}, source
    with tempfile.TemporaryDirectory() as folder:
        command = [
            sys.executable,
            "-m",
            "checks.cli",
            "run",
            *claims,
            "--budget",
            budget,
            "--seed",
            str(seed),
            "--engine",
            engine,
            "--store",
            os.path.join(folder, "budget.sqlite"),
            "--json",
        ]
        if engine != "serial":
            command += ["--workers", str(workers)]
        began = time.perf_counter()
        proc = subprocess.Popen(
            command, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=env, cwd=cwd
        )
        sampler = _PeakMemory(proc.pid)
        out, _ = proc.communicate()
        wall = time.perf_counter() - began
        peak = sampler.stop()
    if proc.returncode not in (0, 1):
        raise RuntimeError(f"theorem-check run --budget {budget} exited {proc.returncode}")
    return wall, peak, json.loads(out)


def _families():
    out = subprocess.run(
        [sys.executable, "-m", "checks.cli", "list", "--json"],
        capture_output=True,
        text=True,
        check=True,
    )
    return {c["id"]: c["family"] for c in json.loads(out.stdout)["claims"]}


def _by_family(doc, families):
    by_family = {}
    for c in doc["claims"]:
        family = families.get(c["id"], "?")
        by_family[family] = by_family.get(family, 0.0) + c["seconds"]
    return by_family


def _totals(doc):
    """A run's trials, trial seconds and whether every claim behaved as expected."""
    claims = doc["claims"]
    return (
        sum(c["trials"] for c in claims),
        sum(c["seconds"] for c in claims),
        all(c["verdict"] == "as-expected" for c in claims),
    )


def _ratio(before, after):
    return f"{before / after:.1f}x" if after > 0 else "-"


def report(results, families, baselines=None):
    """The Markdown report of ``{budget: (wall, peak, document)}`` (and of the baseline's
    runs, ``{budget: (wall, peak, document)}``, beside them when given)."""
    baselines = baselines or {}
    lines = [
        "| budget | code | trials | wall (s, best) | peak memory (MB) | trial seconds (sum) "
        "| verdict |",
        "|---|---|---|---|---|---|---|",
    ]
    for budget, (wall, peak, doc) in results.items():
        rows = [("baseline", baselines[budget])] if budget in baselines else []
        for code, (w, p, d) in rows + [("current", (wall, peak, doc))]:
            trials, seconds, ok = _totals(d)
            lines.append(
                f"| {budget} | {code} | {trials} | {w:.1f} | {p / 2**20:.0f} | {seconds:.1f} | "
                f"{'as expected' if ok else 'UNEXPECTED'} |"
            )
        if budget in baselines:
            before_wall, _, before_doc = baselines[budget]
            before_seconds, seconds = _totals(before_doc)[1], _totals(doc)[1]
            lines.append(
                f"| {budget} | ratio | | {_ratio(before_wall, wall)} | | "
                f"{_ratio(before_seconds, seconds)} | |"
            )
    for budget, (_, _, doc) in results.items():
        base = baselines.get(budget)
        by_family = _by_family(doc, families)
        base_family = _by_family(base[2], families) if base else {}
        base_claims = {c["id"]: c for c in base[2]["claims"]} if base else {}
        lines += ["", f"Trial seconds by family, `--budget {budget}`:", ""]
        if base:
            lines += ["| family | baseline | current | ratio |", "|---|---|---|---|"]
        else:
            lines += ["| family | seconds |", "|---|---|"]
        for family, seconds in sorted(by_family.items(), key=lambda kv: -kv[1]):
            if base:
                before = base_family.get(family, 0.0)
                lines.append(
                    f"| {family} | {before:.1f} | {seconds:.1f} | {_ratio(before, seconds)} |"
                )
            else:
                lines.append(f"| {family} | {seconds:.1f} |")
        lines += ["", f"The ten slowest claims, `--budget {budget}`:", ""]
        if base:
            lines += [
                "| claim | trials | seconds | per trial | baseline seconds |",
                "|---|---|---|---|---|",
            ]
        else:
            lines += ["| claim | trials | seconds | per trial |", "|---|---|---|---|"]
        for c in sorted(doc["claims"], key=lambda c: -c["seconds"])[:10]:
            row = (
                f"| {c['id']} | {c['trials']} | {c['seconds']:.1f} | "
                f"{c['seconds'] / max(1, c['trials']):.2f} |"
            )
            if base:
                before = base_claims.get(c["id"])
                row += f" {before['seconds']:.1f} |" if before else " - |"
            lines.append(row)
    return "\n".join(lines)


def latex_table(results, baselines=None, command=""):
    """The budgets' row table as LaTeX (booktabs), for the paper's ``tables/budgets.tex``."""
    from checks.latex import latex_escape

    baselines = baselines or {}
    rows = []
    for budget, (wall, peak, doc) in results.items():
        runs = [("baseline", baselines[budget])] if budget in baselines else []
        for code, (w, p, d) in runs + [("current", (wall, peak, doc))]:
            trials, seconds, _ = _totals(d)
            rows.append(
                f"{budget} & {code} & {trials} & {w:.1f} & {p / 2**20:.0f} & {seconds:.1f} \\\\"
            )
    return "\n".join(
        [
            "\\begin{table}[htbp]",
            "  \\centering",
            "  \\begin{tabular}{llrrrr}",
            "    \\toprule",
            "    budget & code & trials & wall (s) & peak memory (MB) & trial seconds \\\\",
            "    \\midrule",
            *("    " + row for row in rows),
            "    \\bottomrule",
            "  \\end{tabular}",
            f"  \\caption{{What a budget costs on 2 cores: {latex_escape(command)}.}}",
            "  \\label{tab:budgets}",
            "\\end{table}",
            "",
        ]
    )


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budgets", nargs="+", choices=BUDGETS, default=["quick"])
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--engine", default="joblib", choices=("serial", "joblib", "dask"))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--claims", nargs="*", default=[], help="claim ids (default: every one)")
    parser.add_argument(
        "--baseline", metavar="DIR", help="a checkout of earlier code to run beside this one"
    )
    parser.add_argument(
        "--latex", metavar="FILE", help="also write the budgets' table as LaTeX (the paper's)"
    )
    args = parser.parse_args(argv)
    if args.baseline is not None and not os.path.isdir(os.path.join(args.baseline, "checks")):
        parser.error(f"--baseline must be a checkout of theorem-check, got {args.baseline!r}")
    if not sys.platform.startswith("linux"):
        parser.error("the peak memory is read from /proc: Linux only")
    if args.repeats < 1:
        parser.error(f"--repeats must be at least 1, got {args.repeats}")
    results, baselines = {}, {}
    sources = [("current", None)]
    if args.baseline is not None:
        sources.insert(0, ("baseline", args.baseline))
    for budget in args.budgets:
        best = {}
        for _ in range(args.repeats):
            for code, source in sources:
                wall, peak, doc = run_budget(
                    budget,
                    claims=args.claims,
                    engine=args.engine,
                    workers=args.workers,
                    seed=args.seed,
                    source=source,
                )
                print(f"{budget} ({code}): {wall:.1f} s, {peak / 2**20:.0f} MB", file=sys.stderr)
                if code not in best or wall < best[code][0]:
                    best[code] = (wall, max(peak, best[code][1]) if code in best else peak, doc)
        results[budget] = best["current"]
        if "baseline" in best:
            baselines[budget] = best["baseline"]
    command = (
        f"python -m benchmarks.claims --budgets {' '.join(args.budgets)} --repeats "
        f"{args.repeats} --engine {args.engine} --workers {args.workers}"
        f"{' --baseline ' + args.baseline if args.baseline else ''}"
    )
    print(f"`{command}`, {time.strftime('%Y-%m-%d')}, {os.cpu_count()} cores\n")
    print(report(results, _families(), baselines))
    if args.latex:
        with open(args.latex, "w") as out:
            out.write(latex_table(results, baselines, f"{command}, {time.strftime('%Y-%m-%d')}"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
