r"""Claims on the approximate LP with basis functions (de Farias & Van Roy 2003).

Reward form: :math:`\hat\theta` solves :math:`\min c^\top\Phi\theta` s.t.
:math:`\Phi\theta \ge T\Phi\theta` pairwise, :math:`c` a probability vector.

What was checked against the source. The performance bound (Theorem 1) and the Lyapunov
refinement (Theorem 3) could not be checked against the paper's text: no copy of it was found
(searches on its title and on the bound's notation returned only citing papers' abstracts). So
both are implemented as the versions proven in the docstrings below (in reward form), with
:math:`H` taken as the maximum over actions: :math:`(H\psi)(x) = \max_a \sum_y P_a(x,
y)\psi(y)`. The constant-feature bound is derived in a few lines below.

Instance families: ``random`` (random sparse MDPs, Gaussian features with a constant column,
random weights) and ``queue`` (:func:`theory.examples.controlled_queue`, quadratic basis
``1, x/N, (x/N)^2``, geometric weights :math:`c(x) \propto \xi^x`).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from checks.claim import Claim, Outcome, budgets
from checks.instances import random_finite_mdp, random_weights
from checks.references import (
    LP_ACCURACY,
    margin_parts,
    optimal_solution,
    promise_margin,
    value_scale,
    within,
)
from solvers.alp import (
    alp_min_violation,
    alp_program,
    approximate_lp,
    best_linf_fit,
    feasible_point,
)
from solvers.lp import LinearProgram, solve_lp
from theory.examples import (
    controlled_queue,
    geometric_weights,
    polynomial_features,
    random_features,
    two_absorbing_states,
)
from theory.mdp import FiniteMDP, solve_policy_system
from theory.numerics import UNIT_ROUNDOFF

ALP_DISCOUNTS = (0.8, 0.9, 0.95, 0.99)
# The largest accepted violation of an ALP row: the backends' primal feasibility tolerance
# (1e-7), relative to the reward scale (for the minimal violation s*) or to the size of the
# row's terms (for a solution V; see _row_violation_promise).
FEASIBILITY_TOL = 1e-7
CROSS_CHECK_ROWS = 20_000
U = UNIT_ROUNDOFF


def sample_alp_instance(
    rng, max_states=20, max_features=5, queue_states=(200, 500), queue_share=0.3
):
    if rng.random() < queue_share:
        N = int(rng.choice(queue_states))
        gamma = float(rng.choice([0.9, 0.95, 0.99]))
        mdp = controlled_queue(N, gamma=gamma, arrival=float(rng.uniform(0.2, 0.4)))
        return {
            "family": "queue",
            "mdp": mdp,
            "Phi": polynomial_features(N, 2),
            "c": geometric_weights(N, float(rng.choice([0.95, 0.99, 0.999]))),
            "nu": geometric_weights(N, 0.99),
        }
    mdp = random_finite_mdp(
        rng, min_states=4, max_states=max_states, max_actions=3, gammas=ALP_DISCOUNTS
    )
    K = int(rng.integers(1, min(max_features, mdp.n_states) + 1))
    return {
        "family": "random",
        "mdp": mdp,
        "Phi": random_features(rng, mdp.n_states, K),
        "c": random_weights(rng, mdp.n_states),
        "nu": random_weights(rng, mdp.n_states),
    }


def _solve(instance):
    """The ALP solution and the certified V* (policy iteration) of an instance."""
    mdp, Phi, c = instance["mdp"], instance["Phi"], instance["c"]
    alp = approximate_lp(mdp, Phi, c)
    exact = optimal_solution(mdp)
    return alp, exact


def _promises(mdp, alp, exact, *, optimality_slack=None):
    """The parts of a margin that hold every bound entering a tolerance to its promise
    (:mod:`checks.references`): the ALP's row violation to the backend's feasibility tolerance
    (:func:`_row_violation_promise`), the reference ``V*`` to its certified accuracy, and
    an LP's optimality slack (gap and dual norm times residual) to ``LP_ACCURACY``. A tolerance
    recomputed from the answer under test would otherwise pass any answer: ``V >= V* -
    rho(V)/(1-gamma)`` holds for *every* ``V`` when ``rho`` is measured on ``V``."""
    parts = {"reference_promise": promise_margin(exact.value_error_bound, mdp)}
    if alp is not None:
        parts["alp_feasibility_promise"] = _row_violation_promise(mdp, alp.V, alp.bellman_violation)
    if optimality_slack is not None:
        parts["lp_optimality_promise"] = 1 - optimality_slack / (LP_ACCURACY * value_scale(mdp))
    return parts


def _row_violation_promise(mdp, V, violation):
    """``1 - violation / (FEASIBILITY_TOL (max(1, R_max) + (1 + gamma) |V|_inf))``: a row
    ``R + gamma P V - V`` is held to the feasibility tolerance relative to the size of its terms,
    as the backends and the constraint generation hold it (at gamma = 0.99 the terms are about
    200 R_max, and the 1e4-state queue's rows were violated by 1e-3 = 1e-7 R_max)."""
    terms = max(1.0, mdp.reward_bound) + (1 + mdp.gamma) * float(np.abs(V).max())
    return 1 - violation / (FEASIBILITY_TOL * terms)


def _base(instance, alp):
    mdp = instance["mdp"]
    return {
        "family": instance["family"],
        "n_states": mdp.n_states,
        "n_actions": mdp.n_actions,
        "n_features": instance["Phi"].shape[1],
        "gamma": mdp.gamma,
        "solve_seconds": 0.0 if alp is None else alp.seconds,
        "rounds": 0 if alp is None else alp.lp_result.info.get("rounds", 0),
    }


def feasibility_margin(instance):
    r"""Margin :math:`(\tau - s^*)/\max(1, R_{max})` with :math:`s^*` the smallest uniform
    violation (:func:`solvers.alp.alp_min_violation`): the ALP is feasible iff
    :math:`s^* = 0`, and a positive :math:`s^*` proves infeasibility quantitatively.

    The theorem's proof: with the constant column first, :math:`\theta = (R_{max}/(1-\gamma))
    e_1` gives :math:`\Phi\theta = R_{max}/(1-\gamma) \ge R_a + \gamma R_{max}/(1-\gamma)`;
    that witness's own violation is reported (``witness_violation``, 0 up to round-off).
    Tolerance :math:`\tau = 10^{-7}\max(1, R_{max})`: HiGHS's primal feasibility tolerance in
    reward units. In the counterexamples (two absorbing states with reward ``r`` and
    :math:`\phi = (1, -1)`), :math:`s^* = r` exactly.
    """
    mdp, Phi = instance["mdp"], instance["Phi"]
    s_star = alp_min_violation(mdp, Phi).s_star
    r_scale = max(1.0, mdp.reward_bound)
    witness = None
    if np.all(Phi[:, 0] == 1.0):
        theta = np.zeros(Phi.shape[1])
        theta[0] = mdp.reward_bound / (1 - mdp.gamma)
        V = Phi @ theta
        witness = max(0.0, float((mdp.bellman(V) - V).max()))
    return Outcome(
        margin=(FEASIBILITY_TOL * r_scale - s_star) / r_scale,
        quantities={
            "family": instance["family"],
            "n_states": mdp.n_states,
            "s_star": s_star,
            "witness_violation": witness,
        },
        tolerance=FEASIBILITY_TOL * r_scale,
        tolerance_note="HiGHS primal feasibility tolerance in reward units",
    )


def sample_no_constant_instance(rng, max_states=12):
    """Counterexamples: the two absorbing states with feature (1, -1) (de Farias & Van Roy's
    constant-feature hypothesis dropped), or a
    random MDP with an absorbing rewarded state where every feature vanishes."""
    gamma = float(rng.choice(ALP_DISCOUNTS))
    if rng.random() < 0.5:
        mdp, Phi = two_absorbing_states(gamma, reward=float(rng.uniform(0.1, 2.0)))
        return {"family": "two-absorbing", "mdp": mdp, "Phi": Phi * rng.uniform(0.1, 10)}
    from theory.examples import random_mdp

    S = int(rng.integers(3, max_states + 1))
    base = random_mdp(rng, S, 2, n_successors=int(rng.integers(1, S + 1)), gamma=gamma)
    z = int(rng.integers(S))
    P = base.P.tolil()
    for a in range(2):
        P[z * 2 + a, :] = 0
        P[z * 2 + a, z] = 1.0
    R = base.R.copy()
    R[z] = rng.uniform(0.1, 1.0)
    Phi = random_features(rng, S, int(rng.integers(1, S)), constant=False)
    Phi[z] = 0.0
    return {"family": "vanishing-feature", "mdp": FiniteMDP(P.tocsr(), R, gamma), "Phi": Phi}


def upper_bound_margin(instance):
    r"""Margin of :math:`\Phi\hat\theta \ge V^*`:
    :math:`(\min(\Phi\hat\theta - V^*_{PI}) + \rho/(1-\gamma) + b)/(R_{max}/(1-\gamma))`.

    A point with :math:`\Phi\theta \ge T\Phi\theta - \rho` satisfies
    :math:`\Phi\theta \ge V^* - \rho/(1-\gamma)` (:mod:`solvers.bellman_lp`); :math:`\rho` is
    the measured ``bellman_violation`` and :math:`b` the certified error of :math:`V^*_{PI}`.
    That inequality holds for *every* vector when :math:`\rho` is measured on it, so
    :math:`\rho` is also held to the backend's feasibility tolerance, and :math:`b` to the
    reference's accuracy, as separate parts of the margin (:func:`_promises`).
    """
    alp, exact = _solve(instance)
    mdp = instance["mdp"]
    gap = float((alp.V - exact.V).min())
    tol = alp.bellman_violation / (1 - mdp.gamma) + exact.value_error_bound
    margin, parts = margin_parts(
        statement=(gap + tol) / value_scale(mdp), **_promises(mdp, alp, exact)
    )
    return Outcome(
        margin=margin,
        quantities={
            **_base(instance, alp),
            "min_gap": gap,
            "bellman_violation": alp.bellman_violation,
            "margin_parts": parts,
        },
        tolerance=tol,
        tolerance_note="ALP row violation / (1 - gamma) + certified error of V*",
    )


def _feasible_bracket(mdp, Phi, c, theta, lp_result, distance_to=None):
    r"""An ALP-feasible point near ``theta`` and how far its objective may be from the optimum.

    ``theta`` is moved along the constant function until every row holds
    (:func:`solvers.alp.feasible_point`), so its objective :math:`F` is an upper bound on the
    optimum :math:`p^*` of ``lp_result``'s program, and ``lp_result.dual_bound`` :math:`D` a
    lower one; the slack :math:`F - D` plus the round-off :math:`(K + S + 1)u\,|c|^\top|\Phi||
    \theta|` of the sums bounds :math:`F - p^*` without standing in returned duals for optimal
    ones (the objective of an infeasible point can lie *below* :math:`p^*` by more than the
    returned duals tell: 6.6e-12 against a bound of 3.2e-12 on a model with rewards of 1e-12).

    With ``distance_to = V`` the objective is the second program's,
    :math:`F = c^\top|V - \Phi\theta|` (any feasible :math:`\theta` with
    :math:`t = |V - \Phi\theta|` is feasible there). Returns ``(V_feasible, F, slack)``."""
    theta, _ = feasible_point(mdp, Phi, theta)
    V = Phi @ theta
    S, K = Phi.shape
    size = np.abs(Phi) @ np.abs(theta)
    if distance_to is None:
        objective = float(c @ V)
    else:
        objective = float(c @ np.abs(distance_to - V))
        size = size + np.abs(distance_to)
    roundoff = (K + S + 1) * U * float(np.abs(c) @ size)
    return V, objective, objective - lp_result.dual_bound + roundoff


def weighted_l1_margin(instance):
    r"""The ALP solution minimizes :math:`\lVert V^* - \Phi\theta\rVert_{1,c}` over the ALP's
    feasible set, checked by a second LP that does not use :math:`\Phi\theta \ge V^*`:
    :math:`\min c^\top t` s.t. :math:`t \ge \pm(V^* - \Phi\theta)` and the ALP constraints.

    Both programs' solutions are first made feasible (:func:`_feasible_bracket`): measured are
    :math:`\ell = c^\top|\Phi\hat\theta' - V^*|` at the ALP's and :math:`o_2 = c^\top|\Phi
    \theta_2' - V^*|` at the second program's. Both are objectives of the second program at
    feasible points, so both are at least its optimum :math:`o_2^*`; and :math:`o_2^* \ge p^*_{ALP}
    - c^\top V^*` (because :math:`|x| \ge x`), while :math:`\ell \le c^\top(\Phi\hat\theta'
    - V^*) + 2\lVert c\rVert_1 b` for the error :math:`b` of :math:`V^*` (a feasible point lies
    above the true :math:`V^*`). Hence :math:`|\ell - o_2| \le s_1 + s_2 + 2\lVert
    c\rVert_1 b` with the two slacks :math:`s_i = F_i - D_i` of :func:`_feasible_bracket`.
    Margin :math:`1 - |\ell - o_2|/\text{tol}`, with the row violation, the slacks and
    :math:`b` held to their promises (:func:`_promises`: the slack of a wrong
    :math:`\hat\theta` is large, however honestly it is computed). The ALP is also solved by
    the other method (constraint generation for a direct solve and vice versa; on programs of at
    most ``CROSS_CHECK_ROWS`` rows, where the direct solve is cheap), and the two feasible
    objectives must agree within the sum of their slacks.
    """
    mdp, Phi, c = instance["mdp"], instance["Phi"], instance["c"]
    alp, exact = _solve(instance)
    V_star = exact.V
    S, K = Phi.shape
    lp1 = alp.lp_result
    lp_alp, _ = alp_program(mdp, Phi, c)
    eye = sp.identity(S, format="csr")
    A = sp.vstack(
        [
            sp.hstack([lp_alp.A_ub, sp.csr_array((lp_alp.n_ub, S))]),
            sp.hstack([sp.csr_array(-Phi), -eye]),
            sp.hstack([sp.csr_array(Phi), -eye]),
        ],
        format="csr",
    )
    b = np.concatenate([lp_alp.b_ub, -V_star, V_star])
    lp2 = LinearProgram(
        np.concatenate([np.zeros(K), c]),
        A_ub=A,
        b_ub=b,
        bounds=[(None, None)] * K + [(0, None)] * S,
    )
    r2 = solve_lp(lp2, backend="highs")
    V_alp, alp_objective, slack1 = _feasible_bracket(mdp, Phi, c, alp.theta, lp1)
    _, o2, slack2 = _feasible_bracket(mdp, Phi, c, r2.x[:K], r2, distance_to=V_star)
    ell = float(c @ np.abs(V_alp - V_star))
    optimality_slack = slack1 + slack2
    tol = optimality_slack + 2 * np.abs(c).sum() * exact.value_error_bound
    # the same ALP by the other method (constraint generation or the whole program): both
    # feasible objectives lie within their own slack above the true optimum
    parts = {}
    if lp_alp.n_ub <= CROSS_CHECK_ROWS:
        generated = lp1.info.get("method") == "constraint-generation"
        other = approximate_lp(
            mdp, Phi, c, method="direct" if generated else "constraint-generation"
        )
        _, other_objective, other_slack = _feasible_bracket(
            mdp, Phi, c, other.theta, other.lp_result
        )
        parts["methods_agree"] = within(abs(other_objective - alp_objective), slack1 + other_slack)
        optimality_slack += other_slack
    margin, parts = margin_parts(
        statement=within(abs(ell - o2), tol),
        **parts,
        **_promises(mdp, alp, exact, optimality_slack=optimality_slack),
    )
    return Outcome(
        margin=margin,
        quantities={
            **_base(instance, alp),
            "alp_weighted_l1_error": ell,
            "second_lp": o2,
            "margin_parts": parts,
        },
        tolerance=tol,
        tolerance_note="both programs' feasible-point objectives less their dual bounds, "
        "+ error of V*",
    )


def _fit_error(V, Phi, theta, weights=None):
    r""":math:`\max_s w(s)|V(s) - (\Phi\theta)(s)|` recomputed from a fit's ``theta`` (an upper
    bound on the minimum whatever the fit reports; its rounding, a few ulps of the values, is
    covered by the bound's slack of the certified error of :math:`V^*`)."""
    residual = np.abs(V - Phi @ theta)
    return float((residual if weights is None else weights * residual).max())


def _fit_is_best(V, Phi, fit, weights=None):
    r"""Part ``fit_is_best``: the fit's recomputed error against a fit found another way.

    :func:`solvers.alp.best_linf_fit` writes the epigraph LP itself; CVXPY's ``norm_inf``
    canonicalizes the same minimization on its own and Clarabel solves it. Its error,
    recomputed from its :math:`\theta`, is an upper bound on the minimum, so if the project's
    fit is optimal within what an LP backend promises (``LP_ACCURACY`` of the weighted values'
    scale), its error exceeds that bound by at most the promise plus the rounding of both
    recomputations. A bound that holds whatever the fit reports: a fit of the wrong program
    (its weights lost on one side of the LP) is feasible, so only a comparison of optima sees
    it (it loosened the right side by 0.05 to 147 on every quick trial, and passed before)."""
    import cvxpy as cp

    w = np.ones(V.size) if weights is None else weights
    theta = cp.Variable(Phi.shape[1])
    problem = cp.Problem(cp.Minimize(cp.norm_inf(cp.multiply(w, V - Phi @ theta))))
    problem.solve(solver="CLARABEL")
    if problem.status != cp.OPTIMAL:
        raise RuntimeError(f"the independent sup-norm fit (CVXPY/Clarabel) ended {problem.status}")
    other = _fit_error(V, Phi, theta.value, weights)
    scale = max(1.0, float((w * np.abs(V)).max()))
    roundoff = float(w.max()) * (
        _fit_roundoff(V, Phi, fit.theta) + _fit_roundoff(V, Phi, theta.value)
    )
    return within(_fit_error(V, Phi, fit.theta, weights) - other, LP_ACCURACY * scale + roundoff)


def _fit_roundoff(V, Phi, theta):
    r"""Two evaluations of the same residual norm differ by at most the rounding of
    :math:`\Phi\theta` (``K`` products and sums) and of the subtraction, twice."""
    K = Phi.shape[1]
    size = float(np.abs(V).max()) + float((np.abs(Phi) @ np.abs(theta)).max())
    return 4 * (K + 2) * UNIT_ROUNDOFF * size


def _bound_margin(lhs, rhs, lhs_slack, rhs_slack, scale):
    """Refuted only beyond doubt: the smallest possible lhs exceeds the largest possible rhs."""
    return ((rhs + rhs_slack) - (lhs - lhs_slack)) / scale


def dfvr_bound_margin(instance):
    r"""Margin of :math:`\lVert V^* - \Phi\hat\theta\rVert_{1,c} \le
    \frac{2}{1-\gamma}\min_\theta\lVert V^* - \Phi\theta\rVert_\infty`.

    The right side's minimum comes from :func:`solvers.alp.best_linf_fit` (its error is
    recomputed from its :math:`\theta`, so it is an upper bound on the minimum whatever the fit
    reports: the check is conservative only through the LP's optimality gap, added as slack);
    the norm the fit reports must equal that recomputation within round-off, a part of its
    own (a misreported norm once went unnoticed), and the fit must be as good as one found
    another way (:func:`_fit_is_best`). The left side is
    measured at the ALP's solution made feasible, with its slack (feasible objective less the
    dual bound, :func:`_feasible_bracket`); both sides move by at most
    :math:`b` (resp. :math:`2b/(1-\gamma)`) with the error :math:`b` of :math:`V^*`. Reports
    ``ratio`` = lhs / rhs: the bound is loose in practice. The slacks are held to their
    promises (:func:`_promises`).
    """
    mdp, Phi, c = instance["mdp"], instance["Phi"], instance["c"]
    alp, exact = _solve(instance)
    fit = best_linf_fit(exact.V, Phi)
    one_minus = 1 - mdp.gamma
    V_alp, _, optimality_slack = _feasible_bracket(mdp, Phi, c, alp.theta, alp.lp_result)
    lhs = float(c @ np.abs(exact.V - V_alp))
    # the fit's error recomputed from its theta, not read from the norm it reports
    fit_error = _fit_error(exact.V, Phi, fit.theta)
    rhs = 2 * fit_error / one_minus
    lhs_slack = optimality_slack + exact.value_error_bound
    rhs_slack = 2 * (exact.value_error_bound + fit.lp_result.duality_gap) / one_minus
    margin, parts = margin_parts(
        statement=_bound_margin(lhs, rhs, lhs_slack, rhs_slack, value_scale(mdp)),
        reported_fit_error=within(
            abs(fit.error - fit_error), _fit_roundoff(exact.V, Phi, fit.theta)
        ),
        fit_is_best=_fit_is_best(exact.V, Phi, fit),
        **_promises(mdp, alp, exact, optimality_slack=optimality_slack + fit.lp_result.duality_gap),
    )
    return Outcome(
        margin=margin,
        quantities={
            **_base(instance, alp),
            "lhs": lhs,
            "rhs": rhs,
            "ratio": lhs / rhs if rhs > 0 else 0.0,
            "margin_parts": parts,
        },
        tolerance=lhs_slack + rhs_slack,
        tolerance_note="LP gaps and residuals, certified error of V*",
    )


def tight_performance_instance(gamma, x):
    r"""A value function for which the performance bound is tight to a factor :math:`1/(1+2x)`.

    Three states: in state 0, action 0 moves to state 1 with reward 0 and action 1 stays with
    reward :math:`1-\gamma`; state 1 moves to state 2, which is absorbing, both with reward 0.
    So :math:`V^* = (1, 0, 0)`. The vector :math:`V = (1 + x, (1 + x)/\gamma, 0)` satisfies
    :math:`V \ge TV` (with equality at state 0), and its greedy action in state 0 is the
    lure, action 0, by :math:`(1-\gamma)x`. With :math:`\nu = e_0`:
    :math:`\nu^\top(V^* - V^\pi) = 1` and
    :math:`\nu^\top(I - \gamma P_\pi)^{-1}(V - V^*) = x + \gamma (1 + x)/\gamma = 1 + 2x`.
    """
    P = np.zeros((2, 3, 3))
    P[0, 0, 1] = P[1, 0, 0] = 1.0
    P[:, 1, 2] = P[:, 2, 2] = 1.0
    R = np.zeros((3, 2))
    R[0, 1] = 1 - gamma
    mdp = FiniteMDP.from_dense(P, R, gamma)
    V = np.array([1 + x, (1 + x) / gamma, 0.0])
    return mdp, V


def sample_performance_instance(rng, tight_share=0.25, **size):
    """An ALP instance, or with probability ``tight_share`` the tight three-state chain of
    :func:`tight_performance_instance` with ``x`` log-uniform in [1e-3, 1e-1]."""
    if rng.random() >= tight_share:
        return sample_alp_instance(rng, **size)
    gamma = float(rng.choice(ALP_DISCOUNTS))
    x = float(10 ** rng.uniform(-3, -1))
    mdp, V = tight_performance_instance(gamma, x)
    return {
        "family": "tight-chain",
        "mdp": mdp,
        "V": V,
        "nu": np.array([1.0, 0.0, 0.0]),
        "x": x,
        "Phi": V[:, None],
    }


def performance_bound_margin(instance):
    r"""Margin of the greedy-policy performance bound, proven here in reward form.

    Statement: if :math:`V \ge TV` and :math:`\pi` is greedy for :math:`V`, then
    :math:`\nu^\top(V^* - V^\pi) \le \frac{1}{1-\gamma}\mu^\top(V - V^*)` with
    :math:`\mu^\top = (1-\gamma)\nu^\top(I - \gamma P_\pi)^{-1}`.

    Proof: :math:`V \ge TV` gives :math:`V \ge V^*`, so :math:`TV \ge TV^* = V^*` and
    :math:`V - TV \le V - V^*`. As :math:`T_\pi V = TV`,
    :math:`V - V^\pi = (I - \gamma P_\pi)^{-1}(V - TV) \le (I - \gamma P_\pi)^{-1}(V - V^*)`,
    and :math:`V^* - V^\pi \le V - V^\pi`; multiply by :math:`\nu^\top \ge 0`.

    With the measured row violation :math:`\rho` (:math:`V \ge TV - \rho`), each step loses at
    most :math:`\rho/(1-\gamma)^2` in total; with the certified errors :math:`b` of :math:`V^*`,
    :math:`e` of :math:`V^\pi` and :math:`o` (1-norm) of the occupancy, the slack is
    :math:`\rho/(1-\gamma)^2 + b(1 + 1/(1-\gamma)) + e + o\lVert V - V^*\rVert_\infty`, and
    each of :math:`\rho, b, e, o` is held to its promise (:func:`_promises`): measured on the
    ALP solution itself, an uncapped :math:`\rho/(1-\gamma)^2` passed :math:`\theta = 0`.

    ``V`` is :math:`\Phi\hat\theta`, except on the ``tight-chain`` family
    (:func:`tight_performance_instance`), where it is given and the bound holds with
    ``ratio`` :math:`= 1/(1 + 2x)` (the theorem is stated for every :math:`V \ge TV`). On the
    queue the greedy policy's value :math:`\nu^\top V^\pi` is reported against
    :math:`\nu^\top V^*`.
    """
    mdp, nu = instance["mdp"], instance["nu"]
    exact = optimal_solution(mdp)
    if "V" in instance:
        alp, V = None, instance["V"]
        violation = max(0.0, float((mdp.bellman(V) - V).max()))
    else:
        alp = approximate_lp(mdp, instance["Phi"], instance["c"])
        V, violation = alp.V, alp.bellman_violation
    pi = mdp.greedy(V)
    ev = mdp.evaluate(pi, full_output=True)
    P_pi = mdp.policy_matrix(pi)
    occ = solve_policy_system(P_pi, nu, mdp.gamma, transpose=True)
    one_minus = 1 - mdp.gamma
    mu = one_minus * occ.V
    lhs = float(nu @ (exact.V - ev.V))
    rhs = float(mu @ (V - exact.V)) / one_minus
    slack = (
        violation / one_minus**2
        + exact.value_error_bound * (1 + 1 / one_minus)
        + ev.error_bound
        + occ.error_bound * float(np.abs(V - exact.V).max())
    )
    promises = _promises(mdp, alp, exact)
    if alp is None:
        promises["violation_promise"] = _row_violation_promise(mdp, V, violation)
    margin, parts = margin_parts(
        statement=_bound_margin(lhs, rhs, slack, 0.0, value_scale(mdp)),
        evaluation_promise=promise_margin(ev.error_bound, mdp),
        occupancy_promise=promise_margin(occ.error_bound, mdp),
        **promises,
    )
    return Outcome(
        margin=margin,
        quantities={
            **_base(instance, alp),
            "lhs": lhs,
            "rhs": rhs,
            "ratio": lhs / rhs if rhs > 0 else 0.0,
            "nu_V_greedy": float(nu @ ev.V),
            "nu_V_star": float(nu @ exact.V),
            "margin_parts": parts,
        },
        tolerance=slack,
        tolerance_note="row violation / (1-gamma)^2 + certified errors of V*, V^pi, mu, each "
        "held to its promise",
    )


def _lyapunov(mdp, Phi, rng_seed):
    """A Lyapunov function psi = Phi v > 0 with beta < 1, drawn near the constant function."""
    rng = np.random.default_rng(rng_seed)
    ones, *_ = np.linalg.lstsq(Phi, np.ones(Phi.shape[0]), rcond=None)
    direction = rng.standard_normal(Phi.shape[1])
    for delta in [0.5 / 2**k for k in range(12)] + [0.0]:
        v = ones + delta * direction
        psi = Phi @ v
        if psi.min() <= 1e-3 * np.abs(psi).max():
            continue
        H = (mdp.P @ psi).reshape(mdp.n_states, mdp.n_actions)
        H = np.where(mdp.available, H, -np.inf).max(axis=1)
        beta = mdp.gamma * float((H / psi).max())
        if beta < 1:
            return psi, beta, delta
    raise AssertionError("the constant function is a Lyapunov function with beta = gamma")


def lyapunov_bound_margin(instance):
    r"""Margin of the Lyapunov refinement, proven here in reward form.

    Statement: for :math:`\psi = \Phi v > 0` with
    :math:`\beta = \gamma\max_x (H\psi)(x)/\psi(x) < 1`,
    :math:`\lVert V^* - \Phi\hat\theta\rVert_{1,c} \le \frac{2c^\top\psi}{1-\beta}
    \min_\theta\lVert V^* - \Phi\theta\rVert_{\infty,1/\psi}`.

    Proof: let :math:`\varepsilon = \lVert V^* - \Phi\theta'\rVert_{\infty,1/\psi}` at the
    minimizer and :math:`\bar V = \Phi\theta' + k\psi` with
    :math:`k = \varepsilon(1+\beta)/(1-\beta)`. Since :math:`T(V^* + w) \le V^* + \gamma Hw` for
    :math:`w \ge 0`, :math:`T\bar V \le V^* + (\varepsilon + k)\beta\psi \le V^* + (k -
    \varepsilon)\psi \le \bar V`: :math:`\bar V` is feasible and lies in the span, and
    :math:`\bar V - V^* \le (\varepsilon + k)\psi = \frac{2\varepsilon}{1-\beta}\psi`. The ALP
    minimizes :math:`c^\top(\Phi\theta - V^*)` over feasible points, hence the bound. With
    :math:`\psi = 1` it is the constant-feature bound.

    :math:`\psi` is drawn as :math:`\Phi v` near the constant function (step halved until
    :math:`\psi > 0` and :math:`\beta < 1`); slacks as in ``alp-de-farias-van-roy-bound``, held
    to their promises; the weighted fit must be as good as one found another way
    (:func:`_fit_is_best`).
    """
    mdp, Phi, c = instance["mdp"], instance["Phi"], instance["c"]
    alp, exact = _solve(instance)
    psi, beta, delta = _lyapunov(mdp, Phi, instance.get("seed", 0))
    fit = best_linf_fit(exact.V, Phi, weights=1.0 / psi)
    V_alp, _, optimality_slack = _feasible_bracket(mdp, Phi, c, alp.theta, alp.lp_result)
    lhs = float(c @ np.abs(exact.V - V_alp))
    factor = 2 * float(c @ psi) / (1 - beta)
    rhs = factor * _fit_error(exact.V, Phi, fit.theta, weights=1.0 / psi)
    lhs_slack = optimality_slack + exact.value_error_bound
    rhs_slack = factor * (exact.value_error_bound / psi.min() + fit.lp_result.duality_gap)
    margin, parts = margin_parts(
        statement=_bound_margin(lhs, rhs, lhs_slack, rhs_slack, value_scale(mdp)),
        fit_is_best=_fit_is_best(exact.V, Phi, fit, weights=1.0 / psi),
        **_promises(mdp, alp, exact, optimality_slack=optimality_slack + fit.lp_result.duality_gap),
    )
    return Outcome(
        margin=margin,
        quantities={
            "margin_parts": parts,
            **_base(instance, alp),
            "lhs": lhs,
            "rhs": rhs,
            "beta": beta,
            "delta": delta,
            "ratio": lhs / rhs if rhs > 0 else 0.0,
        },
        tolerance=lhs_slack + rhs_slack,
        tolerance_note="LP gaps and residuals, certified error of V*",
    )


def sample_lyapunov_instance(rng, **size):
    instance = sample_alp_instance(rng, **size)
    instance["seed"] = int(rng.integers(2**31))
    return instance


# Thorough: 600 trials, queues up to 5e4 states (a reference V* of the 1e5-state queue costs
# 3-5 s of modified PI per trial, which made the family's thorough run take hours).
_TRIALS = budgets(16, 150, 600)
_SIZES = budgets(
    {"max_states": 20, "max_features": 5, "queue_states": (200, 500)},
    {"max_states": 60, "max_features": 8, "queue_states": (1000, 5000)},
    {"max_states": 200, "max_features": 12, "queue_states": (10000, 50000)},
)
# The weighted-L1 claim's second LP has one variable per state: at the thorough budget its
# queues keep the standard budget's sizes (a 5e4-state queue took about 20 s per trial there).
_L1_SIZES = {**_SIZES, "thorough": {**_SIZES["thorough"], "queue_states": (1000, 5000)}}
SOURCE = "de Farias & Van Roy 2003, Oper. Res. 51(6):850-865"

CLAIMS = [
    Claim(
        id="alp-feasible-with-constant-feature",
        title="With a constant basis function the ALP is feasible",
        statement=r"\mathbf 1 \in \operatorname{span}\Phi \Rightarrow "
        r"\{\theta : \Phi\theta \ge T\Phi\theta\} \ne \emptyset",
        source=SOURCE + ", §3",
        hypotheses="finite MDP, 0 <= gamma < 1, a constant column in Phi",
        expect="holds",
        sample=sample_alp_instance,
        evaluate=feasibility_margin,
        trials=_TRIALS,
        strata=({"queue_share": 1.0}, {"queue_share": 0.0}),  # each family by trial index
        sizes=_SIZES,
        errata="The lecture's ALP slide writes alpha for the discount; the constant basis "
        "function is what guarantees feasibility.",
        margin_units="(tolerance - smallest uniform violation) / max(1, R_max)",
    ),
    Claim(
        id="alp-feasible-without-constant-feature",
        title="Without a constant basis function the ALP can be infeasible",
        statement=r"\mathbf 1 \notin \operatorname{span}\Phi \not\Rightarrow "
        r"\{\theta : \Phi\theta \ge T\Phi\theta\} \ne \emptyset",
        source=SOURCE + "",
        hypotheses="drops the constant feature: two absorbing states with phi = (1, -1), or a "
        "rewarded absorbing state where every feature vanishes",
        expect="fails",
        sample=sample_no_constant_instance,
        evaluate=feasibility_margin,
        trials=budgets(10, 100, 1000),
        sizes=budgets({"max_states": 10}, {"max_states": 30}, {"max_states": 100}),
        margin_units="(tolerance - smallest uniform violation) / max(1, R_max)",
    ),
    Claim(
        id="alp-upper-bounds-optimal-value",
        title="The ALP solution is an upper bound on V*",
        statement=r"\Phi\hat\theta \ge V^*",
        source=SOURCE + ", §2 (in reward form)",
        hypotheses="finite MDP, 0 <= gamma < 1, the ALP feasible",
        expect="holds",
        sample=sample_alp_instance,
        evaluate=upper_bound_margin,
        trials=_TRIALS,
        strata=({"queue_share": 1.0}, {"queue_share": 0.0}),  # each family by trial index
        sizes=_SIZES,
        margin_units="(min(Phi theta - V*) + tolerance) / (R_max / (1 - gamma))",
    ),
    Claim(
        id="alp-minimizes-weighted-l1-error",
        title="The ALP minimizes the c-weighted L1 error over its feasible set",
        statement=r"\hat\theta \in \arg\min\{\lVert V^* - \Phi\theta\rVert_{1,c} : "
        r"\Phi\theta \ge T\Phi\theta\}",
        source=SOURCE + ", Lemma 1",
        hypotheses="finite MDP, 0 <= gamma < 1, c > 0, the ALP feasible",
        expect="holds",
        sample=sample_alp_instance,
        evaluate=weighted_l1_margin,
        trials=_TRIALS,
        strata=({"queue_share": 1.0}, {"queue_share": 0.0}),  # each family by trial index
        sizes=_L1_SIZES,
        margin_units="1 - |difference of the two optima| / tolerance",
    ),
    Claim(
        id="alp-de-farias-van-roy-bound",
        title="The de Farias-Van Roy bound with a constant basis function",
        statement=r"\lVert V^* - \Phi\hat\theta\rVert_{1,c} \le \tfrac{2}{1-\gamma}"
        r"\min_\theta \lVert V^* - \Phi\theta\rVert_\infty",
        source=SOURCE + ", Theorem 2; CS 287 Lecture 20",
        hypotheses="a constant column in Phi, c a probability vector, 0 <= gamma < 1",
        expect="holds",
        sample=sample_alp_instance,
        evaluate=dfvr_bound_margin,
        trials=_TRIALS,
        strata=({"queue_share": 1.0}, {"queue_share": 0.0}),  # each family by trial index
        sizes=_SIZES,
        errata="The lecture writes alpha for the discount factor gamma.",
        margin_units="(rhs - lhs + slacks) / (R_max / (1 - gamma)); ratio lhs/rhs reported",
        report_columns=(
            ("S", "n_states"),
            ("A", "n_actions"),
            ("K", "n_features"),
            ("gamma", "gamma"),
            ("lhs", "lhs"),
            ("rhs", "rhs"),
            ("ratio", "ratio"),
            ("seconds", "solve_seconds"),
        ),
    ),
    Claim(
        id="alp-greedy-policy-performance-bound",
        title="Performance of the greedy policy of an ALP solution",
        statement=r"\lVert V^* - V^{\pi}\rVert_{1,\nu} \le \tfrac{1}{1-\gamma}"
        r"\lVert \Phi\hat\theta - V^*\rVert_{1,\mu_{\pi,\nu}},\ "
        r"\mu_{\pi,\nu}^\top = (1-\gamma)\nu^\top(I - \gamma P_\pi)^{-1}",
        source=SOURCE + ", Theorem 1 (proven here in reward form)",
        hypotheses="Phi theta >= T Phi theta (ALP-feasible), pi greedy for Phi theta, nu a "
        "probability vector",
        expect="holds",
        sample=sample_performance_instance,
        evaluate=performance_bound_margin,
        trials=_TRIALS,
        strata=({"tight_share": 1.0}, {"tight_share": 0.0}),  # each family by trial index
        sizes=_SIZES,
        margin_units="(rhs - lhs + slack) / (R_max / (1 - gamma))",
        report_columns=(
            ("S", "n_states"),
            ("gamma", "gamma"),
            ("lhs", "lhs"),
            ("rhs", "rhs"),
            ("ratio", "ratio"),
            ("nu V greedy", "nu_V_greedy"),
            ("nu V*", "nu_V_star"),
        ),
    ),
    Claim(
        id="alp-lyapunov-bound",
        title="The Lyapunov-function refinement of the ALP bound",
        statement=r"\lVert V^* - \Phi\hat\theta\rVert_{1,c} \le "
        r"\tfrac{2c^\top\psi}{1-\beta_\psi}\min_\theta"
        r"\lVert V^* - \Phi\theta\rVert_{\infty,1/\psi}",
        source=SOURCE + ", Theorem 3 (proven here in reward form)",
        hypotheses="psi = Phi v > 0 with beta_psi = gamma max_x (H psi)(x)/psi(x) < 1, "
        "H the maximum over actions",
        expect="holds",
        sample=sample_lyapunov_instance,
        evaluate=lyapunov_bound_margin,
        trials=_TRIALS,
        sizes=_SIZES,
        margin_units="(rhs - lhs + slacks) / (R_max / (1 - gamma))",
        report_columns=(
            ("S", "n_states"),
            ("gamma", "gamma"),
            ("beta", "beta"),
            ("lhs", "lhs"),
            ("rhs", "rhs"),
            ("ratio", "ratio"),
        ),
    ),
]
