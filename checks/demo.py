"""``theorem-check demo``: one random MDP, every solver, certificates side by side.

Each answer is cross-checked against policy iteration: the two agree when
``|V - V_PI| <= bound + bound_PI``, each bound being the method's own proven error bound
(for the generic LP backends, their a-posteriori ``value_error_bound``).
"""

from __future__ import annotations

import numpy as np

GENERIC_LP_MAX_STATES = 5000  # beyond this the generic LP backends take minutes (benchmarks/)


def demo(n_states, n_actions, n_successors, gamma, seed):
    """Solve one random MDP with every solver: ``(mdp, rows, skipped)``, ``skipped`` mapping
    each solver not run to the reason (said, never dropped silently)."""
    from solvers.bellman_lp import bellman_lp
    from solvers.dp import modified_policy_iteration, policy_iteration, value_iteration
    from theory.examples import random_mdp

    rng = np.random.default_rng(np.random.SeedSequence(seed))
    mdp = random_mdp(rng, n_states, n_actions, n_successors=n_successors, gamma=gamma)
    reference = policy_iteration(mdp, throw=False)
    rows, skipped = [], {}

    def record(name, result, gap=float("nan")):
        # a DP result and a Bellman-LP result share V, value_error_bound, seconds, status
        bound, seconds = result.value_error_bound, result.seconds
        ok = bool(result.success)
        err = float("nan")
        if result.V is not None:
            err = float(np.abs(result.V - reference.V).max())
            ok = ok and err <= bound + reference.value_error_bound
        rows.append(
            {
                "method": name,
                "status": result.status.name,
                "seconds": round(seconds, 4),
                "max_abs_diff_to_pi": err,
                "bellman_residual": float(result.bellman_residual),
                "error_bound": float(bound),
                "duality_gap": float(gap),
                "agrees": bool(ok),
            }
        )

    record("policy_iteration", reference)
    for name, solver in (
        ("value_iteration", value_iteration),
        ("modified_policy_iteration", modified_policy_iteration),
    ):
        r = solver(mdp, throw=False)
        record(name, r)
    for backend in ("structured", "highs", "clarabel", "cvxpy"):
        if backend != "structured" and mdp.n_states > GENERIC_LP_MAX_STATES:
            skipped[f"bellman_lp[{backend}]"] = (
                f"not run above GENERIC_LP_MAX_STATES={GENERIC_LP_MAX_STATES} states (the "
                f"generic LP backends take minutes there: benchmarks/mdp_solvers.py)"
            )
            continue
        r = bellman_lp(mdp, backend=backend, throw=False)
        record(f"bellman_lp[{backend}]", r, r.duality_gap)
    return mdp, rows, skipped


def print_table(mdp, rows, stream, skipped=None):
    print(f"demo: {mdp!r}", file=stream)
    print(
        f"{'method':<28}{'status':<12}{'seconds':>9}{'|V-V_PI|':>11}{'residual':>11}"
        f"{'bound':>11}{'gap':>11}  agrees",
        file=stream,
    )
    for r in rows:
        print(
            f"{r['method']:<28}{r['status']:<12}{r['seconds']:>9.3f}"
            f"{r['max_abs_diff_to_pi']:>11.2e}{r['bellman_residual']:>11.2e}"
            f"{r['error_bound']:>11.2e}{r['duality_gap']:>11.2e}  "
            f"{'yes' if r['agrees'] else 'NO'}",
            file=stream,
        )
    for name, reason in (skipped or {}).items():
        print(f"{name:<28}{reason}", file=stream)
