"""Executable claims: a theorem (or a counterexample to a weakened theorem) as code.

A :class:`Claim` carries the statement (LaTeX), its source, its hypotheses, the lecture's erratum
where there is one, an instance generator ``sample(rng, **size)`` and an ``evaluate(instance)``
that returns an :class:`Outcome`. The outcome's ``margin`` is ``>= 0`` exactly when the
statement held on that instance, after the tolerance, which ``evaluate`` derives and documents.

``expect="holds"``: a theorem; it behaved as expected when every trial's margin is ``>= 0``.
``expect="fails"``: a counterexample claim, whose generator builds instances that violate a
hypothesis of a theorem; it behaved as expected when every trial's margin is ``< 0``, i.e. the
statement was violated beyond its tolerance on every constructed instance.

What shows that a check can fail: for a counterexample claim, its own trials; for a theorem,
the tests in ``tests/teeth``, each of which plants a realistic bug in the solver or formula the
claim checks (a dropped discount, a missing 1/2, a wrong sign, a transposed system, a
wrongly normalized estimator, ...) and asserts that the claim then fails on its quick budget,
with a negative margin rather than a crash; every theorem claim is named by at least one of
them (tested). The teeth tests show no more than that: a bug of another kind may pass.

Two conventions keep a tolerance from passing any answer. A bound that enters a tolerance and
is computed from the answer under test (a residual, a reference solve's certificate) is also
held to the accuracy its solver promises, as a separate part of the margin
(:mod:`checks.references`). A statistical claim has a ``level``: the probability that it fails
although its statement is true, for the whole claim at any number of trials.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from theory.errors import InvalidArgumentError

__all__ = ["BUDGETS", "Claim", "Outcome", "budgets", "verdict"]

BUDGETS = ("quick", "standard", "thorough")


def budgets(quick, standard, thorough):
    """A value per budget (a claim's ``trials`` or ``sizes``), in ``BUDGETS`` order."""
    return dict(zip(BUDGETS, (quick, standard, thorough), strict=True))


EXPECT = ("holds", "fails")


@dataclass(frozen=True)
class Outcome:
    """The result of evaluating a claim on one instance.

    Attributes
    ----------
    margin : float
        ``>= 0`` iff the statement held on this instance after the tolerance; units as the claim
        documents (most claims use ``1 - lhs / rhs_with_tolerance``, dimensionless).
    quantities : dict
        The measured quantities (``lhs``, ``rhs``, errors, sizes...), JSON-serializable.
    tolerance : float
        The tolerance used, in the units of the measured gap.
    tolerance_note : str
        One line on where the tolerance comes from (the full derivation is in the docstring of
        the claim's ``evaluate``).
    """

    margin: float
    quantities: Mapping[str, Any] = field(default_factory=dict)
    tolerance: float = 0.0
    tolerance_note: str = ""

    @property
    def held(self):
        return bool(self.margin >= 0)

    def to_dict(self):
        return {
            "margin": _json_float(self.margin),
            "held": self.held,
            "tolerance": _json_float(self.tolerance),
            "tolerance_note": self.tolerance_note,
            "quantities": {k: _jsonable(v, k) for k, v in self.quantities.items()},
        }


def _json_float(x):
    x = float(x)
    return x if math.isfinite(x) else None


MAX_QUANTITY_SIZE = 20_000


def _jsonable(v, name):
    """JSON form of a measured quantity; arrays keep their nesting. A quantity with more than
    ``MAX_QUANTITY_SIZE`` numbers is an error (summarize it in the claim), never truncated."""
    import numpy as np

    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return _json_float(v)
    if isinstance(v, str) or v is None:
        return v
    if isinstance(v, (list, tuple, np.ndarray)):
        if np.size(np.asarray(v, dtype=object)) > MAX_QUANTITY_SIZE:
            raise InvalidArgumentError(
                f"quantity {name!r} has {np.size(np.asarray(v, dtype=object))} entries, more "
                f"than MAX_QUANTITY_SIZE = {MAX_QUANTITY_SIZE}; store a summary"
            )
        return [_jsonable(x, name) for x in v]
    if isinstance(v, Mapping):
        return {str(k): _jsonable(x, f"{name}.{k}") for k, x in v.items()}
    return str(v)


@dataclass(frozen=True)
class Claim:
    """One executable claim (see the module docstring).

    Parameters
    ----------
    id : str
        Stable kebab-case identifier.
    title, statement, source, hypotheses : str
        ``statement`` is LaTeX (math mode content).
    expect : {"holds", "fails"}
    sample : callable ``(rng, **size) -> instance``
    evaluate : callable ``(instance) -> Outcome``
    sizes : mapping budget -> dict of keyword arguments for ``sample``
    trials : mapping budget -> number of trials
    errata : str
        The lecture's erratum for this statement, if any.
    margin_units : str
        What the margin measures.
    report_columns : tuple of (header, quantity) pairs
        Extra columns of the claim's own report table (``claim-ID.tex``): one row per instance
        family (the ``family`` quantity), with the median of each quantity over its trials.
    strata : tuple of dict, optional
        The claim's instance families or code paths, as keyword arguments of ``sample``: trial
        ``t`` draws from stratum ``t mod len(strata)`` (merged over the budget's sizes), so
        that every budget, the quick one included, reaches each of them in its first
        ``len(strata)`` trials (by trial index, not by chance). A claim with fewer quick
        trials than strata is refused.
    level : float, optional
        For a statistical claim: the probability that the claim fails although its statement
        is true, for the *whole* claim at any number of trials (``docs/statistics.md``). Each
        trial then decides at the level ``level / n_trials`` (Bonferroni), passed to ``sample``
        as the keyword ``alpha`` (:meth:`trial_level`), so the claim's false-alarm rate stays at
        ``level`` whatever the budget.
    refutes : str
        For a statistical claim (required with ``level``): what the data of a trial must show
        for it to fail, i.e. the event of probability at most its trial level under a true
        statement. A trial fails only when the data refute the statement, never because an
        estimate did not confirm it.
    tables, figures : callable, optional
        The claim's own report hooks, called with its records of the run (a list of trial
        dicts): ``tables(records) -> [(name, latex)]`` (each written to ``name.tex`` and input
        by the paper) and ``figures(records, directory) -> [paths]``.
    """

    id: str
    title: str
    statement: str
    source: str
    hypotheses: str
    expect: str
    sample: Callable[..., Any]
    evaluate: Callable[[Any], Outcome]
    trials: Mapping[str, int]
    sizes: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    errata: str = ""
    margin_units: str = "1 - lhs / (rhs + tolerance), dimensionless"
    family: str = ""
    report_columns: tuple = ()
    strata: tuple = ()
    level: float | None = None
    refutes: str = ""
    tables: Callable[[list], list] | None = None
    figures: Callable[[list, str], list] | None = None
    instance_key: str = ""

    def __post_init__(self):
        import re

        if not re.fullmatch(r"[a-z0-9]+(-[a-z0-9]+)*(@[A-Za-z0-9_.:]+)?", self.id):
            raise InvalidArgumentError(
                f"claim id must be kebab-case (with '@SOLVER' for a solver contract), got "
                f"{self.id!r}"
            )
        if self.expect not in EXPECT:
            raise InvalidArgumentError(
                f"claim {self.id}: expect must be 'holds' or 'fails', got {self.expect!r}"
            )
        missing = [b for b in BUDGETS if b not in self.trials]
        if missing:
            raise InvalidArgumentError(f"claim {self.id}: trials has no entry for {missing}")
        for b, n in self.trials.items():
            if not isinstance(n, int) or n < 1:
                raise InvalidArgumentError(
                    f"claim {self.id}: trials[{b!r}] must be a positive integer, got {n!r}"
                )

        if self.strata and self.trials["quick"] < len(self.strata):
            raise InvalidArgumentError(
                f"claim {self.id}: its quick budget's {self.trials['quick']} trials cannot "
                f"reach its {len(self.strata)} strata"
            )
        if self.level is not None and not (0 < self.level < 1):
            raise InvalidArgumentError(
                f"claim {self.id}: level must be in (0, 1), got {self.level!r}"
            )
        if self.level is not None and not self.refutes:
            raise InvalidArgumentError(
                f"claim {self.id}: a statistical claim (level={self.level!r}) must say what "
                "its data refute (refutes=...)"
            )

    @property
    def seed_key(self):
        """What the trials' seeds are spawned from (:func:`checks.runner.trial_rng`)."""
        return self.instance_key or self.id

    def size(self, budget, n_trials=None, trial=None):
        """The keyword arguments of ``sample`` for trial ``trial`` on ``budget``: the budget's
        sizes, the trial's stratum (``strata[trial % len(strata)]``; none when ``trial`` is
        None), and for a statistical claim ``alpha``, the level of one of ``n_trials`` trials
        (default: the budget's number)."""
        kwargs = dict(self.sizes.get(budget, self.sizes.get("quick", {})))
        if self.strata and trial is not None:
            kwargs.update(self.strata[int(trial) % len(self.strata)])
        if self.level is not None:
            kwargs["alpha"] = self.trial_level(n_trials or self.trials[budget])
        return kwargs

    @property
    def references(self):
        """The keys of ``paper/references.bib`` that ``source`` cites (by author and year, as
        :func:`checks.bibliography.cited_keys` reads them)."""
        from checks.bibliography import cited_keys

        return cited_keys(self.source)

    def trial_level(self, n_trials):
        """``level / n_trials``: the level at which each trial decides."""
        return self.level / n_trials

    def level_text(self):
        """The claim's level in words, with the per-trial level of each budget."""
        if self.level is None:
            return "deterministic (no statistical decision)"
        per_budget = ", ".join(
            f"{b}: {n} trials at {self.trial_level(n):.2g} each" for b, n in self.trials.items()
        )
        return (
            f"{self.level:g} for the whole claim ({per_budget}); a trial fails when {self.refutes}"
        )


def verdict(expect, margins):
    """``"as-expected"`` or ``"unexpected"`` for a claim's list of trial margins."""
    margins = [m for m in margins if m is not None]
    if not margins:
        return "unexpected"
    if expect == "holds":
        ok = all(m >= 0 for m in margins)
    else:
        ok = all(m < 0 for m in margins)
    return "as-expected" if ok else "unexpected"
