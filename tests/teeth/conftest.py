"""Teeth tests: a planted, realistic bug must make a claim fail on its quick budget.

Each test monkeypatches the solver or formula a claim checks and runs the claim's quick budget
in this process (serial engine, seed 0). ``failing_trials`` returns the trials whose margin is
a finite negative number: a crash of the claim does not count as catching the bug.
"""

import json
import os

import pytest

from checks.registry import get_claim
from checks.runner import run_trials, summarize


def run_claim(claim_id, *, budget="quick", seed=0, stop_at_first_failure=False):
    """The claim's trials on ``budget``; with ``stop_at_first_failure``, a theorem's run ends at
    its first trial with a finite negative margin (that trial alone makes the verdict
    unexpected, so the rest cannot change what the teeth test asserts)."""
    claim = get_claim(claim_id)
    tasks = [(claim_id, t) for t in range(claim.trials[budget])]
    records = []
    for record in run_trials(tasks, root_seed=seed, budget=budget):
        records.append(record)
        failed = record["margin"] is not None and record["margin"] < 0
        if stop_at_first_failure and claim.expect == "holds" and failed:
            break
    return summarize(claim, records), records


@pytest.fixture
def caught(request):
    """``caught(claim_id)`` runs the claim and asserts the planted bug made it fail: the verdict
    is unexpected and at least one trial has a finite negative margin (not merely an error).
    Returns the summary. With ``TEETH_REPORT=path`` set, each result is appended to that file as
    one JSON line (test, claim, trials, failed, worst margin), for the record of what each
    planted bug does; without it, a theorem's run stops at its first failing trial."""

    def check(claim_id, *, budget="quick", seed=0):
        report = os.environ.get("TEETH_REPORT")
        summary, records = run_claim(
            claim_id, budget=budget, seed=seed, stop_at_first_failure=not report
        )
        failing = [r for r in records if r["margin"] is not None and r["margin"] < 0]
        errors = [r["error"].splitlines()[0] for r in records if r["error"]]
        if report:
            with open(report, "a") as out:
                out.write(
                    json.dumps(
                        {
                            "test": request.node.name,
                            "claim": claim_id,
                            "trials": summary["trials"],
                            "failed": len(failing),
                            "errors": len(errors),
                            "worst_margin": min((r["margin"] for r in failing), default=None),
                        }
                    )
                    + "\n"
                )
        assert summary["verdict"] == "unexpected", summary
        assert failing, f"no trial failed with a margin; errors: {errors[:3]}"
        return summary

    return check


@pytest.fixture
def rewritten():
    """``rewritten(module, name, old, new)``: the function ``module.name`` (or the method
    ``module.Class.method``, named ``"Class.method"``) compiled again from its source with the
    text ``old`` (which must occur in it) replaced by ``new``, in a copy of the module's
    namespace: a bug planted inside a function without editing its file. The caller
    monkeypatches it where the claim looks it up."""
    import functools
    import inspect
    import textwrap

    def build(module, name, old, new):
        target = functools.reduce(getattr, name.split("."), module)
        source = textwrap.dedent(inspect.getsource(target))
        assert old in source, f"{old!r} is not in {module.__name__}.{name}"
        namespace = dict(vars(module))
        exec(compile(source.replace(old, new), module.__file__, "exec"), namespace)
        return namespace[name.split(".")[-1]]

    return build


@pytest.fixture
def rewritten_module():
    """``rewritten_module(module, old, new)``: a fresh copy of ``module`` executed from its
    source with ``old`` (which must occur in it) replaced by ``new``: a bug planted in a module
    of numba kernels, where a kernel compiles the helpers it calls into itself, so that a
    rewritten helper takes effect only in kernels compiled again with it. Caching is turned off
    in the copy (its code is not the file's). The caller monkeypatches the copy where the
    solver looks the module up."""
    import types

    def build(module, old, new):
        with open(module.__file__) as file:
            source = file.read()
        assert old in source, f"{old!r} is not in {module.__name__}"
        source = source.replace(old, new).replace("cache=True", "cache=False")
        copy = types.ModuleType(module.__name__)
        copy.__file__ = module.__file__
        exec(compile(source, module.__file__, "exec"), vars(copy))
        return copy

    return build
