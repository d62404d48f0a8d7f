"""The mutation campaign's site enumeration (``benchmarks/planted_bugs.py``): each kind of bug
is planted where it makes sense, and never in docstrings, raises, asserts, raise-only tests or
clock readings."""

from benchmarks.planted_bugs import mutation_sites

SOURCE = '''
import time

import numpy as np


def value(P, r, gamma, n):
    """A docstring with a - b and x.T in it."""
    if gamma >= 1:
        raise ValueError(f"gamma - 1 = {gamma - 1}")
    assert n > 0
    start = time.perf_counter() - 0.0
    V = np.linalg.solve(np.eye(n) - gamma * P.T, r)
    mean = V.sum(axis=0) / n
    return max(V.max(), mean), 1 - V.min(), (n + 1) ** 2


def check_shape(x):
    return x.shape[0] - 1
'''


def _mutated(kind):
    return {s["mutated"] for s in mutation_sites("example.py", SOURCE) if s["kind"] == kind}


def test_every_kind_is_planted_where_it_makes_sense():
    assert "V = np.linalg.solve(np.eye(n) + gamma * P.T, r)" in _mutated("sign")
    assert "V = np.linalg.solve(np.eye(n) - gamma * P, r)" in _mutated("transpose")
    assert "V = np.linalg.solve(np.eye(n) - P.T, r)" in _mutated("factor")
    assert "mean = V.sum(axis=1) / n" in _mutated("axis")
    assert "mean = V.sum(axis=0)" in _mutated("divisor")
    assert "return min(V.max(), mean), 1 - V.min(), (n + 1) ** 2" in _mutated("extremum")
    assert "return max(V.max(), mean), V.min(), (n + 1) ** 2" in _mutated("complement")
    assert "return max(V.max(), mean), 1 - V.min(), (n) ** 2" in _mutated("off-by-one")
    assert "return max(V.max(), mean), 1 - V.min(), (n + 1)" in _mutated("power")


def test_docstrings_raises_asserts_and_clock_readings_are_left_alone():
    lines = {s["line"] for s in mutation_sites("example.py", SOURCE)}
    source = SOURCE.splitlines()
    for k, text in enumerate(source, 1):
        if any(word in text for word in ('"""', "raise", "assert", "perf_counter", ">= 1")):
            assert k not in lines, text


def test_sites_know_their_function():
    functions = {s["function"] for s in mutation_sites("example.py", SOURCE)}
    assert functions == {"value", "check_shape"}


def test_compiled_kernels_are_mapped_to_the_claims_that_call_them():
    """coverage cannot trace numba kernels; the map attributes their lines to the claims that
    called them, and a helper's lines to every claim that called any kernel."""
    import inspect

    import solvers._compiled as compiled
    from benchmarks.planted_bugs import _compiled_lines

    lines = _compiled_lines({"tabular_episodes": ["a"], "trajectories": ["b"]})
    _, first = inspect.getsourcelines(compiled.tabular_episodes.py_func)
    assert lines[("solvers/_compiled.py", first + 5)] == ["a"]
    _, helper = inspect.getsourcelines(compiled._entry.py_func)
    assert lines[("solvers/_compiled.py", helper + 2)] == ["a", "b"]
