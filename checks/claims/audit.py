r"""The audit's solver contracts (:mod:`checks.audit.contracts`), held by the project's own
solvers on every run.

``theorem-check audit`` holds other libraries' solvers to their documented promises through
adapters, promises and certified references (:mod:`checks.audit`). The same machinery, applied
to the project's own adapters (``theorem_check.*``), makes claims that are theorems about the
project's solvers: value iteration and modified policy iteration stopped by the span rule at
``tol`` return values within ``tol/2`` of :math:`V^*` and a ``tol``-optimal policy
(MacQueen 1966; Puterman 1994, Sec. 6.6; :mod:`solvers.dp`); the Bellman LP's solution is
:math:`V^*` to its backend's accuracy; Q-learning with steps :math:`n^{-0.6}` converges.
Putting them in the run means that a bug in the audit's own pieces (an adapter that drops a
parameter, a promise computed wrongly, a reference that is not :math:`V^*`) is caught by
``theorem-check run``, not only by ``theorem-check audit``. Each contract's trials, tolerance
and teeth are those of the audit (``docs/audit.md``, ``tests/teeth/test_audit.py``).

Left to ``theorem-check audit``: policy iteration's and policy evaluation's own contracts
(they are the references the contracts measure against, so in the run they would compare a
computation with itself; their certificates are held by the ``dynamic_programming`` claims),
and other libraries' adapters (whether they keep their promises is a finding about them, not
a theorem).
"""

from __future__ import annotations

from checks.audit.adapters import ADAPTERS
from checks.audit.contracts import audit_claim, contracts_for

# the references themselves (policy iteration is V*'s reference, FiniteMDP.evaluate V^pi's):
# their contracts compare a computation with itself, so they would hold by construction
SAME_AS_REFERENCE = ("theorem_check.pi", "theorem_check.evaluate")
OWN_ADAPTERS = tuple(
    name
    for name, spec in ADAPTERS.items()
    if spec["library"] == "theorem-check" and name not in SAME_AS_REFERENCE
)

CLAIMS = [
    audit_claim(f"{contract}@{name}")
    for name in OWN_ADAPTERS
    for contract in contracts_for(ADAPTERS[name]["kind"])
]
