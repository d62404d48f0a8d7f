"""benchmarks/claims.py: the budget benchmark's process-tree memory and its report."""

import os
import subprocess
import sys

import pytest

from benchmarks.claims import _PeakMemory, _tree, report


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_the_process_tree_includes_children_and_their_memory():
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(5)"])
    try:
        assert child.pid in _tree(os.getpid())
        sampler = _PeakMemory(os.getpid(), every=0.05)
        import time

        time.sleep(0.3)
        assert sampler.stop() > 0
    finally:
        child.kill()
        child.wait()


def test_report_sums_trials_and_seconds_and_ranks_claims():
    doc = {
        "claims": [
            {"id": "a", "trials": 4, "seconds": 2.0, "verdict": "as-expected"},
            {"id": "b", "trials": 2, "seconds": 6.0, "verdict": "as-expected"},
        ]
    }
    text = report({"quick": (3.5, 200 * 2**20, doc)}, {"a": "alp", "b": "pomdp"})
    assert "| quick | current | 6 | 3.5 | 200 | 8.0 | as expected |" in text
    assert text.index("| pomdp | 6.0 |") < text.index("| alp | 2.0 |")
    assert text.index("| b | 2 | 6.0 | 3.00 |") < text.index("| a | 4 | 2.0 | 0.50 |")


def test_report_beside_a_baseline_gives_ratios():
    def doc(a, b):
        return {
            "claims": [
                {"id": "a", "trials": 4, "seconds": a, "verdict": "as-expected"},
                {"id": "b", "trials": 2, "seconds": b, "verdict": "as-expected"},
            ]
        }

    text = report(
        {"quick": (3.0, 2**20, doc(1.0, 2.0))},
        {"a": "alp", "b": "pomdp"},
        {"quick": (12.0, 2**20, doc(4.0, 20.0))},
    )
    assert "| quick | baseline | 6 | 12.0 | 1 | 24.0 | as expected |" in text
    assert "| quick | ratio | | 4.0x | | 8.0x | |" in text
    assert "| pomdp | 20.0 | 2.0 | 10.0x |" in text
    assert "| b | 2 | 2.0 | 1.00 | 20.0 |" in text


def test_latex_table_has_a_row_per_run():
    from benchmarks.claims import latex_table

    doc = {"claims": [{"id": "a", "trials": 3, "seconds": 2.0, "verdict": "as-expected"}]}
    text = latex_table({"quick": (3.0, 2**20, doc)}, {"quick": (6.0, 2**20, doc)}, "cmd_x")
    assert "quick & baseline & 3 & 6.0 & 1 & 2.0 \\\\" in text
    assert "quick & current & 3 & 3.0 & 1 & 2.0 \\\\" in text
    assert "cmd\\_x" in text and "\\label{tab:budgets}" in text
