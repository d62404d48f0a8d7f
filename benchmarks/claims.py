"""What a budget costs: wall time and peak memory of ``theorem-check run --budget B``.

For each budget, the whole run (every claim, or ``--claims``) as a user starts it, in a fresh
process with the engine and workers given (default ``--engine joblib --workers 2``), best of
``--repeats`` wall times; the peak memory is the largest resident size of the whole process
tree (the command and its worker processes), sampled every 0.2 s from ``/proc`` (Linux). The
per-claim and per-family seconds are the trials' own (CPU seconds of the trial, summed), read
from the run's ``--json`` output, so they add up across workers. Prints a Markdown report: one
row per budget, the families by seconds and the ten slowest claims.

    python -m benchmarks.claims --budgets quick standard --repeats 2 > docs/budgets.md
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


def run_budget(budget, *, claims, engine, workers, seed):
    """One ``theorem-check run`` of ``budget``: ``(wall seconds, peak bytes, document)``."""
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
        proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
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


def report(results, families):
    """The Markdown report of ``{budget: (wall, peak, document)}``."""
    lines = [
        "| budget | trials | wall (s, best) | peak memory (MB) | trial seconds (sum) | verdict |",
        "|---|---|---|---|---|---|",
    ]
    for budget, (wall, peak, doc) in results.items():
        trials = sum(c["trials"] for c in doc["claims"])
        seconds = sum(c["seconds"] for c in doc["claims"])
        ok = all(c["verdict"] == "as-expected" for c in doc["claims"])
        lines.append(
            f"| {budget} | {trials} | {wall:.1f} | {peak / 2**20:.0f} | {seconds:.1f} | "
            f"{'as expected' if ok else 'UNEXPECTED'} |"
        )
    for budget, (_, _, doc) in results.items():
        by_family = {}
        for c in doc["claims"]:
            family = families.get(c["id"], "?")
            by_family[family] = by_family.get(family, 0.0) + c["seconds"]
        lines += ["", f"Trial seconds by family, `--budget {budget}`:", ""]
        lines += ["| family | seconds |", "|---|---|"]
        for family, seconds in sorted(by_family.items(), key=lambda kv: -kv[1]):
            lines.append(f"| {family} | {seconds:.1f} |")
        lines += ["", f"The ten slowest claims, `--budget {budget}`:", ""]
        lines += ["| claim | trials | seconds | per trial |", "|---|---|---|---|"]
        for c in sorted(doc["claims"], key=lambda c: -c["seconds"])[:10]:
            lines.append(
                f"| {c['id']} | {c['trials']} | {c['seconds']:.1f} | "
                f"{c['seconds'] / max(1, c['trials']):.2f} |"
            )
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budgets", nargs="+", choices=BUDGETS, default=["quick"])
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--engine", default="joblib", choices=("serial", "joblib", "dask"))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--claims", nargs="*", default=[], help="claim ids (default: every one)")
    args = parser.parse_args(argv)
    if not sys.platform.startswith("linux"):
        parser.error("the peak memory is read from /proc: Linux only")
    if args.repeats < 1:
        parser.error(f"--repeats must be at least 1, got {args.repeats}")
    results = {}
    for budget in args.budgets:
        best = None
        for _ in range(args.repeats):
            wall, peak, doc = run_budget(
                budget, claims=args.claims, engine=args.engine, workers=args.workers, seed=args.seed
            )
            print(f"{budget}: {wall:.1f} s, {peak / 2**20:.0f} MB", file=sys.stderr)
            if best is None or wall < best[0]:
                best = (wall, max(peak, best[1]) if best else peak, doc)
        results[budget] = best
    print(
        f"`python -m benchmarks.claims --budgets {' '.join(args.budgets)} --repeats "
        f"{args.repeats} --engine {args.engine} --workers {args.workers}`, "
        f"{time.strftime('%Y-%m-%d')}, {os.cpu_count()} cores\n"
    )
    print(report(results, _families()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
