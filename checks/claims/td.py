r"""Claims on policy evaluation with linear features: which operators contract in which norm,
the TD fixed point and its bound, LSTD, off-policy divergence, and LSPI on the chain walk.

Sources: the D-norm contraction of :math:`\Pi_D T^{(\lambda)}` and the fixed-point bound are
Tsitsiklis & Van Roy 1997's (whose paper was not read here: both are derived in
:mod:`theory.td`, and the derivations are what the claims rest on); LSTD is Bradtke & Barto
1996's and LSTD(λ) Boyan 2002's, LSPI Lagoudakis & Parr 2003's (the chain walk's optimal policy
right-right-left-left is checked here by policy iteration, not taken from the paper). The θ →
2θ example: two states, :math:`\phi = (1, 2)`, both move to the second, reward 0; weighting both
states equally, the expected TD(0) update is :math:`\theta \mathrel{+}= \alpha\sum_s \phi(s)
(\gamma\phi(s') - \phi(s))\theta = \alpha(1\cdot(2\gamma - 1) + 2(2\gamma - 2))\theta =
\alpha(6\gamma - 5)\theta`, which grows for :math:`\gamma > 5/6` (derived; the stationary
distribution puts all mass on the second state, where TD converges).

Instance families: ``random`` (random sparse MDPs with a random stochastic policy, Gaussian
features), ``funnel`` (chains that send most states to a few, where weightings other than the
stationary one are far from it), and the named chains.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from checks.claim import Claim, Outcome, budgets
from checks.instances import random_finite_mdp
from checks.references import (
    convergence_toward_zero,
    margin_parts,
    optimal_solution,
    runs_for_level,
    within,
)
from solvers.linear_td import (
    expected_pair_transitions,
    expected_transitions,
    lspi,
    lstd,
    lstdq,
    rlstd,
    sample_trajectories,
    sample_transitions,
    td_lambda,
)
from theory.bounds import clopper_pearson, median_confidence_interval
from theory.errors import InvalidModelError
from theory.examples import chain_walk, theta_two_theta
from theory.mdp import FiniteMDP
from theory.numerics import UNIT_ROUNDOFF
from theory.td import (
    projected_bellman_fixed_point,
    projected_bellman_system,
    projection,
    stationary_distribution,
)

U = UNIT_ROUNDOFF
LAMBDAS = (0.0, 0.3, 0.7, 0.95)


# ---------------------------------------------------------------------- instances
def _stochastic_policy(rng, S, A):
    pi = rng.random((S, A)) + 0.05
    return pi / pi.sum(axis=1, keepdims=True)


def _funnel_mdp(rng, S, A, gamma):
    """Every state moves to one of a few sink states (with some spread)."""
    sinks = rng.choice(S, size=max(1, S // 4), replace=False)
    P = np.full((A, S, S), 0.02 / S)
    for a in range(A):
        for s in range(S):
            P[a, s, rng.choice(sinks)] += 0.98
    P /= P.sum(axis=2, keepdims=True)
    return FiniteMDP.from_dense(P, rng.random((S, A)), gamma)


def sample_evaluation(
    rng, max_states=12, max_features=4, funnel_share=0.4, gammas=(0.5, 0.9, 0.99)
):
    """An MDP, a stochastic policy with full support, features, lambda; the policy's chain has
    a unique stationary distribution, positive everywhere (drawn again until it does: with a
    transient state, D is singular and the D-norm only a seminorm)."""
    for _ in range(100):
        gamma = float(rng.choice(list(gammas)))
        if rng.random() < funnel_share:
            S = int(rng.integers(3, max_states + 1))
            family, mdp = "funnel", _funnel_mdp(rng, S, int(rng.integers(1, 3)), gamma)
        else:
            family = "random"
            mdp = random_finite_mdp(rng, min_states=3, max_states=max_states, gammas=(gamma,))
        S, A = mdp.n_states, mdp.n_actions
        if not mdp.all_available:
            continue
        pi = _stochastic_policy(rng, S, A)
        try:
            d = stationary_distribution(mdp.policy_matrix(pi)).d
        except InvalidModelError:  # several recurrent classes: another instance
            continue
        if d.min() < 1e-6:  # a (nearly) transient state
            continue
        K = int(rng.integers(1, min(max_features, S - 1) + 1))
        Phi = rng.normal(size=(S, K))
        return {
            "family": family,
            "mdp": mdp,
            "pi": pi,
            "d": d,
            "Phi": Phi,
            "lam": float(rng.choice(LAMBDAS)),
            "seed": int(rng.integers(2**31)),  # drawn last: the fields above are unchanged
        }
    raise RuntimeError("no instance with a unique stationary distribution in 100 draws")


def _policy_chain(instance):
    mdp, pi = instance["mdp"], instance["pi"]
    return mdp.policy_matrix(pi).toarray(), mdp.policy_reward(pi)


def _linear_part(P, gamma, lam, Pi):
    r"""The linear part :math:`\Pi\,\gamma(1-\lambda)(I - \gamma\lambda P)^{-1}P` of
    :math:`\Pi T^{(\lambda)}`."""
    S = P.shape[0]
    return Pi @ (gamma * (1 - lam) * np.linalg.solve(np.eye(S) - gamma * lam * P, P))


def _operator_roundoff(S, K, gamma, lam, G):
    """Relative error of the computed linear part: the solve with ``I - gamma lam P`` (condition
    at most ``(1 + gamma lam)/(1 - gamma lam)``), the projection's solve with the Gram matrix
    ``G`` (condition ``cond(G)``) and the products of ``S`` terms, each backward stable with
    a constant ``10 S u``."""
    solve = (1 + gamma * lam) / (1 - gamma * lam)
    return 10 * (S + K) * U * (solve + np.linalg.cond(G) + 1)


# ---------------------------------------------------------------------- claims
def policy_operator_margin(instance):
    r""":math:`\lVert T_\pi U - T_\pi V\rVert_\infty \le \gamma\lVert U - V\rVert_\infty` for a
    stochastic :math:`\pi` (with :math:`T_\pi J = r_\pi + \gamma P_\pi J` from the model's own
    policy matrix and reward), at a random pair :math:`U, V` and at the pair :math:`U = V +
    c\mathbf 1`, where a stochastic :math:`P_\pi` makes the inequality an equality (the worst
    case). Tolerance: the round-off of the two applications, :math:`(k + 2)u(|r_\pi| +
    \gamma P_\pi|J|)` per state for rows of ``k`` entries, and of the norms. Margin :math:`1 -
    \text{excess}/\text{tol}` with the excess :math:`\max(0, \text{lhs} - \gamma\lVert U -
    V\rVert_\infty)`, the worse of the two pairs."""
    mdp, pi = instance["mdp"], instance["pi"]
    rng = np.random.default_rng(instance["seed"])
    S = mdp.n_states
    scale = max(1.0, mdp.reward_bound) / (1 - mdp.gamma)
    P, r = mdp.policy_matrix(pi), mdp.policy_reward(pi)
    k = int(np.diff(P.indptr).max())
    Vv = rng.normal(scale=scale, size=S)
    pairs = (rng.normal(scale=scale, size=S), Vv + scale * rng.uniform(0.1, 1.0))
    margins, ratios = [], []
    for Uv in pairs:
        TU, TV = r + mdp.gamma * (P @ Uv), r + mdp.gamma * (P @ Vv)
        lhs = float(np.abs(TU - TV).max())
        rhs = mdp.gamma * float(np.abs(Uv - Vv).max())
        terms = np.abs(r) + mdp.gamma * (abs(P) @ (np.abs(Uv) + np.abs(Vv)))
        tol = 2 * (k + 2) * U * float(terms.max()) + 2 * U * rhs
        margins.append(within(max(0.0, lhs - rhs), tol))
        ratios.append(lhs / rhs if rhs else 0.0)
    return Outcome(
        margin=min(margins),
        quantities={
            "family": instance["family"],
            "n_states": S,
            "ratio_random": ratios[0],
            "ratio_constant_shift": ratios[1],
        },
        tolerance=tol,
        tolerance_note="round-off of two applications of T_pi",
    )


def stationary_contraction_margin(instance):
    r""":math:`\Pi_D T^{(\lambda)}` is a contraction in :math:`\lVert\cdot\rVert_D` with
    modulus :math:`\kappa = \gamma(1-\lambda)/(1-\gamma\lambda)` for the stationary :math:`d`:
    the operator norm of its linear part in the D-norm, :math:`\lVert D^{1/2} L D^{-1/2}
    \rVert_2`, is at most :math:`\kappa` (derivation in :mod:`theory.td`).

    Tolerance: :math:`\kappa` times the relative error of the computed :math:`L`
    (:func:`_operator_roundoff`) times :math:`\sqrt{d_{max}/d_{min}}` (the scaling by
    :math:`D^{\pm1/2}`), plus the stationary solve's residual :math:`\lVert d^\top P -
    d^\top\rVert_1/d_{min}` (a perturbed stationarity shifts :math:`\lVert P\rVert_D` by at most
    that much, to first order)."""
    P, _ = _policy_chain(instance)
    Phi, lam = instance["Phi"], instance["lam"]
    gamma = instance["mdp"].gamma
    S, K = Phi.shape
    stationary = stationary_distribution(P)
    d = stationary.d
    kappa = gamma * (1 - lam) / (1 - gamma * lam)
    L = _linear_part(P, gamma, lam, projection(Phi, d))
    root = np.sqrt(d)
    norm = float(np.linalg.norm(root[:, None] * L / root[None, :], 2))
    G = Phi.T @ (d[:, None] * Phi)
    spread = float(np.sqrt(d.max() / d.min()))
    tol = kappa * _operator_roundoff(S, K, gamma, lam, G) * spread + stationary.residual / d.min()
    return Outcome(
        margin=within(max(0.0, norm - kappa), tol),
        quantities={
            "family": instance["family"],
            "n_states": S,
            "lambda": lam,
            "gamma": gamma,
            "d_norm_of_operator": norm,
            "modulus": kappa,
        },
        tolerance=tol,
        tolerance_note="round-off of the operator, scaled by sqrt(d_max/d_min), + stationarity",
    )


def sample_infinity_expansion(rng, max_states=8):
    """Instances where :math:`\\Pi_D T_\\pi` expands in the sup norm: drawn like
    ``sample_evaluation`` (λ = 0) and kept only when :math:`\\lVert\\Pi_D\\gamma P\\rVert_\\infty
    > 1.05` (rejection sampling: the claim is that such instances exist and are common)."""
    for _ in range(1000):
        instance = sample_evaluation(rng, max_states=max_states, max_features=3)
        instance["lam"] = 0.0
        P, _ = _policy_chain(instance)
        L = _linear_part(P, instance["mdp"].gamma, 0.0, projection(instance["Phi"], instance["d"]))
        if np.abs(L).sum(axis=1).max() > 1.05:
            return instance
    raise RuntimeError("no expanding instance in 1000 draws")


def infinity_contraction_margin(instance):
    r"""Statement under test: :math:`\Pi_D T_\pi` is a non-expansion in the sup norm,
    :math:`\lVert\Pi_D T_\pi U - \Pi_D T_\pi V\rVert_\infty \le \lVert U - V\rVert_\infty`.

    The pair: a random :math:`V` and :math:`U = V + x`, with :math:`x` the sign vector of the
    largest row of the linear part :math:`L = \Pi_D\gamma P_\pi` (the sampler kept the
    instance because :math:`\lVert L\rVert_\infty > 1.05`; that selection is all ``L`` is
    used for). The expansion is then measured by applying the operator itself, the model's
    :math:`T_\pi J = r_\pi + \gamma P_\pi J` (its own policy matrix and reward) followed by
    the projection, :math:`\lVert\Pi_D T_\pi U - \Pi_D T_\pi V\rVert_\infty` with
    :math:`\lVert U - V\rVert_\infty = 1`: a consequence computed without ``L``, so an
    expansion that ``L`` claims and the operator does not show is not counted (an earlier
    version recomputed the sampler's own norm). Tolerance: the round-off of the two
    applications, the operator-roundoff model of :func:`_operator_roundoff` times the size of
    the terms, :math:`\lVert r_\pi\rVert_\infty + \gamma\lVert U\rVert_\infty +
    \gamma\lVert V\rVert_\infty`, over each application. Margin :math:`1 - \text{expansion}
    + \text{tol}`; expected negative."""
    P, r = _policy_chain(instance)
    d, Phi = instance["d"], instance["Phi"]
    gamma = instance["mdp"].gamma
    Pi = projection(Phi, d)
    L = _linear_part(P, gamma, 0.0, Pi)
    i = int(np.abs(L).sum(axis=1).argmax())
    x = np.sign(L[i])
    V = np.random.default_rng(instance["seed"]).normal(size=P.shape[0])
    U = V + x
    mdp, pi = instance["mdp"], instance["pi"]
    P_pi, r_pi = mdp.policy_matrix(pi), mdp.policy_reward(pi)

    def projected_bellman(J):
        return Pi @ (r_pi + gamma * (P_pi @ J))

    expansion = float(np.abs(projected_bellman(U) - projected_bellman(V)).max())
    G = Phi.T @ (d[:, None] * Phi)
    terms = float(np.abs(r_pi).max()) + gamma * (float(np.abs(U).max()) + float(np.abs(V).max()))
    tol = 2 * _operator_roundoff(*Phi.shape, gamma, 0.0, G) * terms * float(np.abs(Pi).sum(1).max())
    return Outcome(
        margin=1 - expansion + tol,
        quantities={
            "family": instance["family"],
            "n_states": P.shape[0],
            "expansion": expansion,
            "norm_of_linear_part": float(np.abs(L).sum(axis=1).max()),
        },
        tolerance=tol,
        tolerance_note="round-off of two applications of the projected operator",
    )


def _dense_lambda_operator(P, r, gamma, lam):
    r"""``(c, L)`` with :math:`T^{(\lambda)}J = c + LJ`: :math:`c = (I - \gamma\lambda P)^{-1}r`
    and :math:`L = \gamma(1-\lambda)(I - \gamma\lambda P)^{-1}P`, formed densely (not
    through :mod:`theory.td`)."""
    resolvent = np.eye(P.shape[0]) - gamma * lam * P
    return np.linalg.solve(resolvent, r), gamma * (1 - lam) * np.linalg.solve(resolvent, P)


def _reference_fixed_point(c, L, gamma, lam, Phi, d):
    r"""The TD(λ) fixed point computed without :mod:`theory.td`'s projected equation: the
    ``S``-dimensional system :math:`(I - \Pi_D L)J = \Pi_D c` of :math:`J = \Pi_D
    T^{(\lambda)}J`, with ``c`` and ``L`` of :func:`_dense_lambda_operator`, solved by a
    dense LU.

    Returns ``(J, bound)`` with a proven bound on :math:`\lVert J - J^*\rVert_D`: since
    :math:`\Pi_D T^{(\lambda)}` is a :math:`\kappa`-contraction in the D-norm,
    :math:`\lVert J - J^*\rVert_D \le \lVert J - \Pi_D T^{(\lambda)}J\rVert_D/(1-\kappa)`;
    the residual is recomputed from the computed :math:`\Pi_D`, :math:`L` and :math:`c`, whose
    relative error :func:`_operator_roundoff` bounds (applied to :math:`\lVert c\rVert_\infty
    + \lVert J\rVert_\infty`, which dominates the D-norm of the error it makes)."""
    S, K = Phi.shape
    Pi = projection(Phi, d)
    J = np.linalg.solve(np.eye(S) - Pi @ L, Pi @ c)
    residual = J - Pi @ (c + L @ J)
    kappa = gamma * (1 - lam) / (1 - gamma * lam)
    G = Phi.T @ (d[:, None] * Phi)
    rounding = _operator_roundoff(S, K, gamma, lam, G) * (
        float(np.abs(c).max()) + float(np.abs(J).max())
    )
    return J, (float(np.sqrt(d @ residual**2)) + rounding) / (1 - kappa)


def _projected_residual(c, L, gamma, lam, Phi, d, theta, G):
    r""":math:`\max\lvert\Phi^\top D(T^{(\lambda)}\Phi\theta - \Phi\theta)\rvert`, the
    residual of the projected equation at ``theta``, with :math:`T^{(\lambda)}J = c + LJ` from
    :func:`_dense_lambda_operator`; and the tolerance of comparing it with the
    library's: each of the two evaluations of :math:`T^{(\lambda)}\Phi\theta - \Phi\theta`
    errs by at most the operator's relative round-off :math:`\epsilon_{op}`
    (:func:`_operator_roundoff`) times the size of what it adds,
    :math:`\lVert c\rVert_\infty + 2\lVert\Phi\theta\rVert_\infty`, and
    :math:`\Phi^\top D` scales that by at most :math:`\max\lvert\Phi\rvert` (:math:`\sum d =
    1`): :math:`2\max\lvert\Phi\rvert\,\epsilon_{op}(\lVert c\rVert_\infty +
    2\lVert\Phi\theta\rVert_\infty)`."""
    S, K = Phi.shape
    v = Phi @ theta
    residual = float(np.abs(Phi.T @ (d * (c + L @ v - v))).max())
    size = float(np.abs(c).max()) + 2 * float(np.abs(v).max())
    tolerance = 2 * float(np.abs(Phi).max()) * _operator_roundoff(S, K, gamma, lam, G) * size
    return residual, tolerance


def fixed_point_bound_margin(instance):
    r""":math:`\lVert\Phi\theta^* - V^\pi\rVert_D \le \frac{1-\lambda\gamma}{1-\gamma}\lVert
    \Pi_D V^\pi - V^\pi\rVert_D` for the TD(λ) fixed point :math:`\theta^*` (derivation in
    :mod:`theory.td`), with :math:`V^\pi` from a certified policy evaluation (bound :math:`b`).

    Two parts. (i) ``statement``: the bound, with the fixed point :math:`J` of
    :func:`_reference_fixed_point` (an ``S``-dimensional dense solve that does not pass through
    :func:`theory.td.projected_bellman_fixed_point`, with its own proven error bound
    :math:`e_J`). Tolerance: the left side moves by at most :math:`b + e_J`, the right by the
    factor times :math:`b` (:math:`\lVert\cdot\rVert_D \le \lVert\cdot\rVert_\infty` since
    :math:`\sum d = 1`; the projection has D-norm 1), plus the round-off of the norms,
    :math:`10(S+K)u` of the value scale each. (ii) ``fixed_point``: the library's
    :math:`\Phi\theta^*` (:func:`theory.td.projected_bellman_fixed_point`, the answer under
    test) within :math:`e_J + \operatorname{cond}(A)\,\epsilon_{op}\,s` of :math:`J`, where
    :math:`\epsilon_{op}` is the relative error of the assembled system
    (:func:`_operator_roundoff`), :math:`\operatorname{cond}(A)` amplifies it through the
    ``K x K`` solve (backward stable), and :math:`s = \max(1, \lVert V^\pi\rVert_\infty)` is
    the value scale. Neither tolerance reads the answer under test: an earlier version let its
    residual in the projected equation widen the slack, and a fixed point returned as
    :math:`0.9\theta^*`, :math:`0.5\theta^*` or 0 with its own residual then held on every
    trial. (iii) ``reported_residual``: the residual the library reports with its answer, a
    certificate, against the one recomputed here (:func:`_projected_residual`). Refuted only
    beyond doubt (``_bound_margin`` of the ALP claims)."""
    mdp, pi, Phi, lam = instance["mdp"], instance["pi"], instance["Phi"], instance["lam"]
    P, r = _policy_chain(instance)
    d = stationary_distribution(P).d
    gamma = mdp.gamma
    theta, reported_residual = projected_bellman_fixed_point(P, r, gamma, lam, Phi, d)
    evaluation = mdp.evaluate(pi, full_output=True)
    V, b = evaluation.V, evaluation.error_bound
    c, L = _dense_lambda_operator(P, r, gamma, lam)
    J, reference_error = _reference_fixed_point(c, L, gamma, lam, Phi, d)
    factor = (1 - lam * gamma) / (1 - gamma)
    Pi = projection(Phi, d)
    lhs = float(np.sqrt(d @ (J - V) ** 2))
    rhs = factor * float(np.sqrt(d @ (Pi @ V - V) ** 2))
    scale = max(1.0, float(np.abs(V).max()))
    roundoff = 10 * (Phi.shape[0] + Phi.shape[1]) * U * scale * (1 + factor)
    lhs_slack = b + reference_error + roundoff
    rhs_slack = factor * b + roundoff
    A, _ = projected_bellman_system(P, r, gamma, lam, Phi, d)
    G = Phi.T @ (d[:, None] * Phi)
    solve_error = np.linalg.cond(A) * _operator_roundoff(*Phi.shape, gamma, lam, G) * scale
    fixed_point_error = float(np.sqrt(d @ (Phi @ theta - J) ** 2))
    residual, residual_tol = _projected_residual(c, L, gamma, lam, Phi, d, theta, G)
    margin, parts = margin_parts(
        statement=((rhs + rhs_slack) - (lhs - lhs_slack)) / scale,
        fixed_point=within(fixed_point_error, reference_error + solve_error),
        reported_residual=within(abs(reported_residual - residual), residual_tol),
    )
    return Outcome(
        margin=margin,
        quantities={
            "family": instance["family"],
            "n_states": Phi.shape[0],
            "lambda": lam,
            "lhs": lhs,
            "rhs": rhs,
            "ratio": lhs / rhs if rhs else 0.0,
            "fixed_point_error": fixed_point_error,
            "parts": parts,
        },
        tolerance=lhs_slack + rhs_slack,
        tolerance_note="certified error of V^pi and of the reference fixed point, round-off",
    )


def lstd_margin(instance):
    r"""Expected LSTD (every transition of the model weighted by :math:`d(s)P_\pi(s'|s)`, the
    stationary :math:`d`) solves the projected Bellman equation: its :math:`\theta` equals the
    fixed point computed by :func:`theory.td.projected_bellman_fixed_point` (λ = 0), two
    independent assemblies of the same :math:`K \times K` system (a sparse count matrix against
    dense products).

    Tolerance: each assembly computes :math:`A = \Phi^\top D(\Phi - \gamma P\Phi)` and
    :math:`b = \Phi^\top Dr` with entrywise errors at most :math:`(S + 2)u` times
    :math:`|\Phi|^\top D(|\Phi| + \gamma P|\Phi|)` and :math:`|\Phi|^\top D|r|`, *not* times
    :math:`|A|`: at :math:`\gamma = 0.99` the difference :math:`\Phi - \gamma P\Phi` cancels, and a
    tolerance of :math:`\mathrm{cond}(A)` times :math:`u` failed 2 of 1000 thorough trials
    (one feature, :math:`\mathrm{cond} = 1`, errors of 3e-13 against 1.5e-13). A solve then
    moves :math:`\theta` by at most :math:`\lVert A^{-1}\rVert_\infty(\lVert\delta
    A\rVert_\infty\lVert\theta\rVert_\infty + \lVert\delta b\rVert_\infty)` (first order, factor
    1.01), plus the backward error of the solve itself, :math:`(K + 2)u` times the same; twice,
    for the two computations."""
    mdp, pi, Phi = instance["mdp"], instance["pi"], instance["Phi"]
    P, r = _policy_chain(instance)
    d = stationary_distribution(P).d
    exact, _ = projected_bellman_fixed_point(P, r, mdp.gamma, 0.0, Phi, d)
    fit = lstd(expected_transitions(mdp, pi, d), Phi, mdp.gamma)
    error = float(np.abs(fit.theta - exact).max())
    S, K = Phi.shape
    absPhi = np.abs(Phi)
    size_A = absPhi.T @ (d[:, None] * (absPhi + mdp.gamma * (np.abs(P) @ absPhi)))
    size_b = absPhi.T @ (d * np.abs(r))
    delta_A = (S + K + 4) * U * float(np.abs(size_A).sum(axis=1).max())
    delta_b = (S + K + 4) * U * float(size_b.max())
    inverse = float(np.abs(np.linalg.inv(fit.A)).sum(axis=1).max())
    theta_size = float(np.abs(exact).max())
    tol = 2 * 1.01 * inverse * (delta_A * theta_size + delta_b)
    return Outcome(
        margin=within(error, tol),
        quantities={
            "family": instance["family"],
            "n_states": S,
            "n_features": K,
            "condition": fit.condition,
            "error": error,
        },
        tolerance=tol,
        tolerance_note="assembly errors (with cancellation) through |A^-1|, twice",
    )


def sample_recursive(rng, max_states=12, max_features=4, max_transitions=1500):
    """An instance of :func:`sample_evaluation`, a trajectory length and an RLSTD prior."""
    instance = sample_evaluation(rng, max_states=max_states, max_features=max_features)
    instance["n"] = int(rng.integers(20, max_transitions + 1))
    instance["prior"] = float(rng.choice([1e-2, 1.0, 1e2]))
    return instance


def _filter(x, decay):
    """``y_t = decay * y_{t-1} + x_t`` along the rows of ``x``."""
    from scipy.signal import lfilter

    return lfilter([1.0], [1.0, -decay], x, axis=0)


def _rlstd_tolerance(data, Phi, gamma, lam, prior, batch):
    r"""First-order round-off bound on :math:`\lVert\hat\theta_{rec} - \hat\theta_{batch}
    \rVert_2` (derivation in :func:`rlstd_margin`), from the reference quantities only: the
    exact-arithmetic systems :math:`A_k` and their inverses, never the recursive answer."""
    n, K = len(data), Phi.shape[1]
    here, there = Phi[data.states], Phi[data.next_states]
    z = _filter(here, gamma * lam)
    z_abs = _filter(np.abs(here), gamma * lam)
    z_err = 2 * U * _filter(z_abs, gamma * lam)  # rounding of the trace recursion
    v = here - gamma * there
    v_abs = np.abs(here) + gamma * np.abs(there)
    r = data.rewards
    A_k = prior * np.eye(K) + np.cumsum(z[:, :, None] * v[:, None, :], axis=0)
    A_k = np.concatenate([prior * np.eye(K)[None], A_k])  # A_0 .. A_n
    C_k = np.linalg.inv(A_k)
    C_n = C_k[-1]
    b = (z * r[:, None]).sum(axis=0)
    theta = C_n @ b
    # local error of each Sherman-Morrison step, entrywise, from C_{k-1}
    C_prev = np.abs(C_k[:-1])
    Cz = np.einsum("kij,kj->ki", C_prev, np.abs(z))
    vC = np.einsum("ki,kij->kj", v_abs, C_prev)
    denominator = np.abs(1.0 + np.einsum("ki,kij,kj->k", v, C_k[:-1], z))
    size_s = 1.0 + np.einsum("ki,ki->k", v_abs, Cz)
    outer = Cz[:, :, None] * vC[:, None, :] / denominator[:, None, None]
    local = (K + 4) * U * (C_prev + outer * (2 + size_s / denominator)[:, None, None])
    local_norm = np.linalg.norm(local, axis=(1, 2))  # Frobenius >= 2-norm
    local_norm = np.concatenate([[U / prior], local_norm])  # C_0 = I / prior, rounded
    amplification = np.linalg.norm(C_n @ A_k, 2, axis=(1, 2)) ** 2
    delta_C = float((amplification[:-1] * local_norm[:-1]).sum() + local_norm[-1])
    # perturbations of the data shared by both computations: traces and differences
    data_A = (z_err[:, :, None] * v_abs[:, None, :]).sum(axis=0) + 2 * U * (
        z_abs[:, :, None] * v_abs[:, None, :]
    ).sum(axis=0)
    data_b = np.abs(z_err * r[:, None]).sum(axis=0)
    size_A = (z_abs[:, :, None] * v_abs[:, None, :]).sum(axis=0)
    size_b = np.abs(z_abs * r[:, None]).sum(axis=0)
    norm_C = np.linalg.norm(C_n, 2)
    theta_norm = np.linalg.norm(theta)
    data_part = norm_C * (np.linalg.norm(data_A, 2) * theta_norm + np.linalg.norm(data_b))
    recursive = (
        delta_C * np.linalg.norm(b)
        + norm_C * (n + 2) * U * np.linalg.norm(size_b)  # b summed transition by transition
        + (K + 2) * U * np.linalg.norm(np.abs(C_n) @ np.abs(b))  # theta = C b
        + data_part
    )
    _, L, Uf = sla.lu(batch.A + prior * np.eye(K))
    backward = 3 * K * U * np.linalg.norm(np.abs(L) @ np.abs(Uf), 2)
    S = Phi.shape[0]
    assembly = (n + S + K + 4) * U
    batch_part = (
        norm_C
        * (
            (assembly * np.linalg.norm(size_A, 2) + backward) * theta_norm
            + assembly * np.linalg.norm(size_b)
        )
        + data_part
    )
    first_order = delta_C * np.linalg.norm(A_k[-1], 2)
    return 1.01 * (recursive + batch_part), float(first_order)


def rlstd_margin(instance):
    r"""Recursive LSTD(λ) (Sherman–Morrison from :math:`C_0 = I/\text{prior}`) equals batch
    LSTD(λ) with ``ridge = prior`` on the same trajectory: both compute :math:`(\text{prior}
    \cdot I + A)^{-1}b` (exact in exact arithmetic; Bradtke & Barto 1996's RLS form).

    Tolerance, a first-order round-off bound computed from the exact-arithmetic systems
    :math:`A_k = \text{prior}\cdot I + \sum_{t\le k}z_tv_t^\top` and :math:`C_k = A_k^{-1}`
    (never from the recursive answer, which would make any answer pass). Each computed
    Sherman–Morrison step adds a local error :math:`F_k`, entrywise at most :math:`(K+4)u
    \bigl(|C| + \tfrac{(|C||z|)(|v|^\top|C|)}{|s|}(2 + \tfrac{1 + |v|^\top|C||z|}{|s|})\bigr)`
    with :math:`s = 1 + v^\top Cz` (products of :math:`K` terms, the cancellation in
    :math:`s`); the remaining updates are the map :math:`C \mapsto (C^{-1} + \sum_{j>k}
    z_jv_j^\top)^{-1}`, whose derivative at :math:`C_k` is
    :math:`dC \mapsto (C_nA_k)\,dC\,(A_kC_n)`, so
    :math:`\lVert\hat C_n - C_n\rVert_2 \le \sum_k\lVert C_nA_k\rVert_2^2\lVert F_k\rVert_F`.
    Add: :math:`b` summed transition by transition (:math:`(n+2)u`), the product :math:`C_nb`,
    and the rounding of the traces (:math:`|\delta z_t| \le 2u\sum_j(\gamma\lambda)^{t-j}\bar
    z_j`, :math:`\bar z` the trace of :math:`|\phi|`) and of :math:`v_t` (:math:`2u\bar v_t`),
    through :math:`\lVert C_n\rVert`. The batch side: the assembly's sums of at most
    :math:`n + S` terms (:math:`(n+S+K+4)u\sum_t\bar z_t\bar v_t^\top`), the same data
    perturbation, and the LU solve's backward error :math:`3Ku\lVert|L||U|\rVert`, through
    :math:`\lVert C_n\rVert`. Factor 1.01 for the neglected second-order terms, whose size
    relative to the first-order ones is ``first_order`` (reported; below 1e-5 on the instances
    tried). The bound is worst-case: it exceeds the observed error by 10^2 to 10^7, most where
    an intermediate :math:`A_k` (not symmetric) is nearly singular."""
    mdp, pi, Phi, lam = instance["mdp"], instance["pi"], instance["Phi"], instance["lam"]
    data = sample_transitions(mdp, pi, instance["n"], np.random.default_rng(instance["seed"]))
    prior = instance["prior"]
    recursive = rlstd(data, Phi, mdp.gamma, lam=lam, prior=prior)
    batch = lstd(data, Phi, mdp.gamma, lam=lam, ridge=prior)
    error = float(np.linalg.norm(recursive.theta - batch.theta))
    tol, first_order = _rlstd_tolerance(data, Phi, mdp.gamma, lam, prior, batch)
    return Outcome(
        margin=within(error, tol),
        quantities={
            "family": instance["family"],
            "n_states": Phi.shape[0],
            "n_features": Phi.shape[1],
            "transitions": len(data),
            "lambda": lam,
            "prior": prior,
            "error": error,
            "first_order": first_order,
            "condition": batch.condition,
        },
        tolerance=tol,
        tolerance_note="first-order round-off of the Sherman-Morrison recursion and the batch "
        "solve, from the exact systems",
    )


TD_RUNS, TD_STEPS, TD_SPACING, TD_GROUP = 200, 65_536, 16, 50
TD_LEVEL = 1e-3


def sample_td_runs(rng, alpha=TD_LEVEL, max_states=12, runs=TD_RUNS, steps=TD_STEPS):
    """An instance of :func:`sample_evaluation` with gamma in {0.5, 0.9} whose expected TD(λ)
    iteration leaves its transient within the budget (:func:`_mean_iteration_ratio`; drawn
    again otherwise), the number of runs and their length, and the trial's level."""
    for _ in range(100):
        instance = sample_evaluation(rng, max_states=max_states, gammas=(0.5, 0.9))
        instance.update(runs=runs_for_level(runs, alpha), steps=steps, alpha=alpha)
        if _mean_iteration_ratio(instance) <= TD_ASYMPTOTIC_RATIO:
            return instance
    raise RuntimeError("no instance whose mean TD iteration converges in the budget in 100 draws")


def _mean_iteration_ratio(instance):
    r"""The ratio :math:`\bar e_n/\bar e_{n/256}` of the errors of the *expected* TD(λ)
    iteration :math:`\bar\theta_{t+1} = \bar\theta_t + \alpha_t(b - A\bar\theta_t)` (the
    mean dynamics of the ODE method, with the stationary :math:`A, b` of
    :func:`theory.td.projected_bellman_system`) under the claim's step sizes, from 0 (0 when
    its error at :math:`n/256` is already at round-off)."""
    P, r = _policy_chain(instance)
    mdp, Phi, lam, d = instance["mdp"], instance["Phi"], instance["lam"], instance["d"]
    A, b = projected_bellman_system(P, r, mdp.gamma, lam, Phi, d)
    exact, _ = projected_bellman_fixed_point(P, r, mdp.gamma, lam, Phi, d)
    step = _td_step_size(instance)
    n = instance["steps"]
    theta = np.zeros_like(exact)
    errors = {}
    for t in range(1, n + 1):
        theta = theta + step(t) * (b - A @ theta)
        if t in (n // 256, n):
            errors[t] = float(np.sqrt(d @ (Phi @ (theta - exact)) ** 2))
    scale = float(np.sqrt(d @ (Phi @ exact) ** 2))
    if errors[n // 256] <= 1e-12 * max(1.0, scale):
        return 0.0
    return errors[n] / errors[n // 256]


def _td_step_size(instance):
    r""":math:`\alpha_t = \alpha_0/(1 + t/100)^{0.7}` with :math:`\alpha_0 = (1-\gamma\lambda)/
    (2\max_s\lVert\phi(s)\rVert^2)` (so that one step cannot overshoot: the trace's norm is at
    most :math:`\max\lVert\phi\rVert/(1-\gamma\lambda)`)."""
    gamma, lam, Phi = instance["mdp"].gamma, instance["lam"], instance["Phi"]
    first = (1 - gamma * lam) / (2 * float(np.max(np.sum(Phi**2, axis=1))))

    def step(t):
        return first / (1 + t / 100) ** 0.7

    return step


# stochastic approximation with steps t^-0.7 fluctuates at the scale sqrt(alpha_t) = t^-0.35
# around its limit (Kushner & Yin): 256 times the steps divide the error by 256^0.35
TD_ASYMPTOTIC_RATIO = 256**-0.35


def td_lambda_margin(instance):
    r"""TD(λ) with linear features, on-policy, with steps :math:`\alpha_t \propto
    (1 + t/100)^{-0.7}` (Σα = ∞, Σα² < ∞), approaches the TD(λ) fixed point :math:`\theta^*`
    of the projected Bellman equation (Tsitsiklis & Van Roy 1997, Theorem 1, derived in
    :mod:`theory.td` and computed exactly by :func:`theory.td.projected_bellman_fixed_point`).

    Runs: 200 independent trajectories of 65536 steps from uniform starts (simulated 50 at a
    time), all started at :math:`\theta = 0`; the error
    :math:`e = \lVert\Phi(\theta_t - \theta^*)\rVert_D` after :math:`t = n/256` and
    :math:`n` (and :math:`n/16`, reported). Decision
    (``checks.references.convergence_toward_zero``): the statement that the median run's ratio
    :math:`e_n/e_{n/256}` is at most :math:`\tau = \sqrt\rho` is refuted when its lower
    confidence bound :math:`\ell` exceeds :math:`\tau`, with
    :math:`\rho = 256^{-0.35} = 0.14` the ratio by which the fluctuations of stochastic
    approximation (of size :math:`\sqrt{\alpha_t}`) shrink over 256 times the steps; a TD
    that heads for another point stalls at its bias, ratio near 1. The claim has level
    :math:`10^{-3}` as a whole, a trial decides at :math:`10^{-3}/n_{trials}`. Margin
    :math:`1 - \ell/\tau`.

    Within the budget. The argument needs the transient to have decayed: the error of the
    expected iteration (the ODE method's mean dynamics, computed exactly) decays as
    :math:`\exp(-\mu\sum\alpha_t)` with :math:`\mu` the smallest decay rate of :math:`A` in the
    D-metric, which is tiny where :math:`D` puts little mass on states the features need (the
    funnel chains) or where λ near 1 makes the steps small (:math:`\alpha_0 \propto
    1-\gamma\lambda`). On 30 thorough trials drawn without this condition, 7 failed, every
    one with a mean-iteration ratio :math:`\bar e_n/\bar e_{n/256}` of 0.25-0.85: the sampled
    TD followed its slow mean. So an instance is kept only if its mean iteration falls by
    :math:`\rho` between the checkpoints (checked exactly from the model, never from the
    runs), and :math:`\gamma \le 0.9` (at 0.99 hardly any instance qualifies). The theorem
    holds on the others too; this budget cannot show it.

    Why 200 runs: with one feature the error is one Gaussian coordinate and a run's ratio is a
    ratio of two absolute Gaussians, heavy-tailed; with 100 runs two of 30 thorough trials
    came within 0.013 of the threshold (bounds 0.374 and 0.377 against 0.379, median ratios
    0.17 and 0.21)."""
    mdp, pi, Phi, lam, d = (instance[k] for k in ("mdp", "pi", "Phi", "lam", "d"))
    P, r = _policy_chain(instance)
    exact, _ = projected_bellman_fixed_point(P, r, mdp.gamma, lam, Phi, d)
    n = instance["steps"]
    rng = np.random.default_rng(instance["seed"])
    spacing = TD_SPACING
    checkpoints = [0, spacing - 1, spacing**2 - 1]
    errors = []
    for group in _trajectory_groups(mdp, pi, n, rng, instance["runs"]):
        result = td_lambda(
            group,
            Phi,
            mdp.gamma,
            lam=lam,
            alpha=_td_step_size(instance),
            record_every=n // spacing**2,
        )
        errors.append(
            np.array(
                [
                    np.sqrt((d[:, None] * (Phi @ (result.history[k] - exact).T) ** 2).sum(axis=0))
                    for k in checkpoints
                ]
            ).T
        )
    errors = np.concatenate(errors)
    margin, decision = convergence_toward_zero(
        errors[:, 0], errors[:, -1], instance["alpha"], TD_ASYMPTOTIC_RATIO
    )
    return Outcome(
        margin=margin,
        quantities={
            "family": instance["family"],
            "n_states": Phi.shape[0],
            "n_features": Phi.shape[1],
            "lambda": lam,
            "gamma": mdp.gamma,
            "median_errors": np.median(errors, axis=0).tolist(),
            **decision,
        },
        tolerance=decision["threshold"],
        tolerance_note="order-statistic bound for the median error ratio against the square "
        "root of the asymptotic ratio",
    )


RATE_RUNS, RATE_FIRST, RATE_DOUBLINGS = 200, 1024, 6


def sample_lstd_rate(rng, alpha=TD_LEVEL, max_states=12, runs=RATE_RUNS):
    """An instance of :func:`sample_evaluation` with gamma in {0.5, 0.9} and lambda 0, the
    number of runs, and the trial's level."""
    instance = sample_evaluation(rng, max_states=max_states, gammas=(0.5, 0.9))
    instance.update(lam=0.0, runs=runs_for_level(runs, alpha / 2), alpha=alpha)
    return instance


def _trajectory_groups(mdp, pi, n, rng, runs, group=TD_GROUP):
    """``runs`` trajectories, simulated and yielded ``group`` at a time (memory: one group's
    arrays)."""
    for start in range(0, runs, group):
        yield sample_trajectories(mdp, pi, n, rng, runs=min(group, runs - start))


def lstd_rate_margin(instance):
    r"""Sampled LSTD(0) on one on-policy trajectory converges to the TD(0) fixed point
    :math:`\theta^*` at the rate :math:`n^{-1/2}`: :math:`\sqrt n(\theta_n - \theta^*)` has a
    Gaussian limit (LSTD is a smooth function :math:`A_n^{-1}b_n` of two ergodic averages, each
    with a central limit theorem: Bradtke & Barto 1996's consistency with the delta method), so
    :math:`E\lVert\Phi(\theta_n - \theta^*)\rVert_D^2 \propto n^{-1}`.

    Test on the fitted rate: 200 independent trajectories of :math:`1024\cdot2^6 = 65536`
    steps; in each, LSTD on the first :math:`n = 1024, 2048, \dots, 65536` transitions and the
    slope :math:`\beta` of the least-squares line through :math:`(\log n, \log e_n^2)`. The
    statement: the median run's slope lies within :math:`[-1.5, -0.5]`, the midpoints between
    the exponent −1 of the :math:`n^{-1/2}` rate and those of its neighbours, no convergence
    (0) and the rate :math:`n^{-1}` (−2). It is refuted when a distribution-free two-sided
    interval :math:`[\ell, u]` for the median slope (order statistics; level :math:`10^{-3}`
    for the whole claim, split over the trials, each side at half the trial's level) lies
    wholly outside it: :math:`\ell > -0.5` (too slow, e.g. a biased estimator) or :math:`u <
    -1.5` (too fast). An estimator with a bias stalls (slope toward 0). Starting at
    :math:`n = 1024` keeps the pre-asymptotic part out: from :math:`n = 256` the early errors,
    dominated by nearly singular systems, made the median slope -1.27 on one instance. With one
    feature the error is a single Gaussian coordinate and :math:`\log e^2` varies most; 200
    runs keep its interval within about ±0.25 at the thorough budget's level. Margin
    :math:`\min(-0.5 - \ell, u + 1.5)/0.5`."""
    mdp, pi, Phi, d = (instance[k] for k in ("mdp", "pi", "Phi", "d"))
    P, r = _policy_chain(instance)
    exact, _ = projected_bellman_fixed_point(P, r, mdp.gamma, 0.0, Phi, d)
    sizes = RATE_FIRST * 2 ** np.arange(RATE_DOUBLINGS + 1)
    rng = np.random.default_rng(instance["seed"])
    slopes, finals = [], []
    x = np.log(sizes)
    runs = _trajectory_groups(mdp, pi, int(sizes[-1]), rng, instance["runs"])
    for data in (trajectory for group in runs for trajectory in group):
        squared = []
        for n in sizes:
            fit = lstd(data.head(int(n)), Phi, mdp.gamma, throw=False)
            if not fit.success:  # a singular prefix system: this run has no estimate there
                squared.append(np.nan)
                continue
            squared.append(float(d @ (Phi @ (fit.theta - exact)) ** 2))
        squared = np.array(squared)
        keep = np.isfinite(squared) & (squared > 0)
        slopes.append(np.polyfit(x[keep], np.log(squared[keep]), 1)[0])
        finals.append(np.sqrt(squared[-1]))
    lower, upper = median_confidence_interval(slopes, instance["alpha"])
    return Outcome(
        margin=min(-0.5 - lower, upper + 1.5) / 0.5,
        quantities={
            "family": instance["family"],
            "n_states": Phi.shape[0],
            "n_features": Phi.shape[1],
            "gamma": mdp.gamma,
            "median_slope": float(np.median(slopes)),
            "slope_interval": [lower, upper],
            "median_final_error": float(np.median(finals)),
        },
        tolerance=0.5,
        tolerance_note="order-statistic interval for the median fitted slope, refuting when it "
        "lies beyond a midpoint to the neighbouring rates",
    )


def positive_definite_margin(instance):
    r"""With the stationary :math:`d`, the TD(λ) matrix :math:`A` of the projected Bellman
    equation (:func:`theory.td.projected_bellman_system`) satisfies :math:`x^\top Ax \ge
    (1-\kappa)\lVert\Phi x\rVert_D^2` for every :math:`x`, :math:`\kappa =
    \gamma(1-\lambda)/(1-\gamma\lambda)`: the smallest generalized eigenvalue :math:`\mu` of
    :math:`\tfrac12(A + A^\top)v = \mu\Phi^\top D\Phi v` is at least :math:`1 - \kappa`
    (derived from the D-norm contraction in :mod:`theory.td`; it is what makes expected TD(λ)
    converge for small steps, and it fails without stationarity: the θ → 2θ example).

    Tolerance: the relative error of the computed :math:`A` (:func:`_operator_roundoff`, which
    covers the solve with :math:`I - \gamma\lambda P` and the Gram matrix) plus the stationary
    solve's residual over :math:`d_{min}`. Margin :math:`1 - \max(0, (1-\kappa) - \mu)/\text{tol}`.
    """
    P, r = _policy_chain(instance)
    Phi, lam = instance["Phi"], instance["lam"]
    gamma = instance["mdp"].gamma
    stationary = stationary_distribution(P)
    d = stationary.d
    A, _ = projected_bellman_system(P, r, gamma, lam, Phi, d)
    G = Phi.T @ (d[:, None] * Phi)
    mu = float(sla.eigh(0.5 * (A + A.T), G, eigvals_only=True)[0])
    kappa = gamma * (1 - lam) / (1 - gamma * lam)
    tol = _operator_roundoff(*Phi.shape, gamma, lam, G) + stationary.residual / d.min()
    return Outcome(
        margin=within(max(0.0, (1 - kappa) - mu), tol),
        quantities={
            "family": instance["family"],
            "n_states": Phi.shape[0],
            "lambda": lam,
            "smallest_eigenvalue": mu,
            "one_minus_modulus": 1 - kappa,
        },
        tolerance=tol,
        tolerance_note="round-off of A and of the Gram matrix, + stationarity",
    )


def sample_two_theta(rng, above=True):
    gamma = float(rng.uniform(5 / 6 + 0.01, 0.99) if above else rng.uniform(0.05, 5 / 6 - 0.01))
    mdp, Phi = theta_two_theta(gamma)
    return {
        "family": "theta-2theta",
        "mdp": mdp,
        "Phi": Phi,
        "alpha": float(rng.uniform(0.01, 0.2)),
    }


def off_policy_margin(instance):
    r"""Statement under test: expected TD(0) with both states weighted equally converges on the
    θ → 2θ example, i.e. its iteration factor :math:`1 - \alpha A` (with :math:`A` from LSTD on
    the equally weighted transitions, checked against the closed form :math:`5 - 6\gamma`) has
    modulus at most 1; 200 iterations from :math:`\theta = 1` show the growth. Margin
    :math:`1 - |1 - \alpha A|` (plus :math:`8u`); holds below :math:`\gamma = 5/6`, fails above.
    The closed form must agree with LSTD's :math:`A` to :math:`16u(1 + 6\gamma)`."""
    mdp, Phi, alpha = instance["mdp"], instance["Phi"], instance["alpha"]
    data = expected_transitions(mdp, np.zeros(2, dtype=np.int64), np.ones(2))
    fit = lstd(data, Phi, mdp.gamma, throw=False)
    A = float(fit.A[0, 0])
    factor = 1 - alpha * A
    theta = factor**200
    closed = 5 - 6 * mdp.gamma
    margin, parts = margin_parts(
        statement=1 - abs(factor) + 8 * U,
        closed_form=within(abs(A - closed), 16 * U * (1 + 6 * mdp.gamma)),
    )
    return Outcome(
        margin=margin,
        quantities={
            "family": "theta-2theta",
            "gamma": mdp.gamma,
            "alpha": alpha,
            "A": A,
            "factor": factor,
            "theta_after_200": theta,
            "margin_parts": parts,
        },
        tolerance=8 * U,
        tolerance_note="round-off of the factor",
    )


CHAIN_FAMILIES = ("chain-walk-4", "chain-walk-50", "chain")


def sample_chain(rng, family=None):
    """Lagoudakis & Parr's 4-state chain walk, the 50-state one, or a random chain (length
    4-29, one to three rewarded states, success 0.6-0.95); ``family`` fixes which (the
    claims' strata), drawn at random when None."""
    u = rng.random()
    if family is not None:  # the stratum, the draw above kept for the stream
        u = {"chain-walk-4": 0.0, "chain-walk-50": 0.2, "chain": 0.35}[family]
    if u < 0.2:
        return {"family": "chain-walk-4", "mdp": chain_walk(4)}
    if u < 0.35:
        return {"family": "chain-walk-50", "mdp": chain_walk(50)}
    n = int(rng.integers(4, 30))
    rewarded = rng.choice(n, size=int(rng.integers(1, 4)), replace=False)
    mdp = chain_walk(
        n,
        rewarded=rewarded,
        success=float(rng.uniform(0.6, 0.95)),
        gamma=float(rng.choice([0.8, 0.9, 0.95])),
    )
    return {"family": "chain", "mdp": mdp}


def _polynomial_pair_features(S, A):
    """Features :math:`(1, x, x^2)`, :math:`x = s/(S-1)`, of the state in the block of the
    action, row ``s*A + a`` (scaled so that the 50-state walk's Gram matrix stays well
    conditioned)."""
    states = np.arange(S, dtype=float) / max(S - 1, 1)
    table = np.column_stack([np.ones(S), states, states**2])
    Phi = np.zeros((S * A, 3 * A))
    for a in range(A):
        Phi[np.arange(S) * A + a, 3 * a : 3 * a + 3] = table
    return Phi


def lspi_margin(instance):
    r"""LSPI with tabular features :math:`\phi(s,a) = e_{sA+a}` and exact LSTDQ data (every
    transition weighted by the uniform pair distribution times :math:`P`) returns an optimal
    policy: on the 4-state chain walk right-right-left-left. Margin: the smallest advantage
    :math:`Q^*(s, \pi_{LSPI}(s)) - \max_a Q^*(s,a)` over the states, over the value scale,
    plus the tolerance :math:`2\gamma b` for the certified error :math:`b` of :math:`V^*`
    (ties between optimal actions are optimal too). Reports the iterations and, on the 4-state
    walk, the policy; and, not decided, what LSPI returns on the same data with polynomial
    features :math:`(1, s, s^2)` per action (Lagoudakis & Parr's choice for the 4-state walk)
    and whether that policy is optimal. With tabular features and exact data LSTDQ is an exact
    policy evaluation, so LSPI *is* policy iteration here: this claim checks the LSTDQ/LSPI
    machinery in its exact case; the approximate case of the paper, polynomial features and
    sampled data, is ``lspi-approximate-policy-iteration-bound``."""
    mdp = instance["mdp"]
    S, A = mdp.n_states, mdp.n_actions
    data = expected_pair_transitions(mdp, np.full((S, A), 1.0 / (S * A)))
    result = lspi(data, np.eye(S * A), mdp.gamma, A)
    exact = optimal_solution(mdp)
    Q = mdp.q_values(exact.V)
    advantage = Q[np.arange(S), result.policy] - Q.max(axis=1)
    scale = max(1.0, mdp.reward_bound) / (1 - mdp.gamma)
    tol = 2 * mdp.gamma * exact.value_error_bound
    polynomial = lspi(data, _polynomial_pair_features(S, A), mdp.gamma, A, throw=False)
    polynomial_advantage = Q[np.arange(S), polynomial.policy] - Q.max(axis=1)
    return Outcome(
        margin=(float(advantage.min()) + tol) / scale,
        quantities={
            "family": instance["family"],
            "n_states": S,
            "iterations": result.iterations,
            "polynomial_policy": "".join("LR"[a] for a in polynomial.policy) if S <= 8 else "",
            "polynomial_status": polynomial.status.name,
            "polynomial_optimal": bool(polynomial_advantage.min() >= -tol),
            "policy": "".join("LR"[a] for a in result.policy) if S <= 50 else "",
            "optimal": "".join("LR"[a] for a in exact.policy) if S <= 50 else "",
        },
        tolerance=tol,
        tolerance_note="certified error of V*",
    )


API_SAMPLES = 5000


API_RUNS = 20
API_SUCCESS = 0.9


def sample_sampled_chain(rng, family=None, alpha=TD_LEVEL):
    """A chain walk (the 4-state walk of Lagoudakis & Parr, the 50-state one, or a random chain
    as in :func:`sample_chain`; ``family`` fixes which, the claim's strata), the seed of the
    sampled data, and the trial's level."""
    instance = sample_chain(rng, family=family)
    instance["seed"] = int(rng.integers(2**31))
    instance["alpha"] = alpha
    return instance


def _api_run(mdp, rng):
    """LSPI on ``API_SAMPLES`` transitions of the uniform policy with polynomial features:
    ``(data, features, result)``."""
    S, A = mdp.n_states, mdp.n_actions
    data = sample_transitions(mdp, np.full((S, A), 1.0 / A), API_SAMPLES, rng, start=0)
    Phi = _polynomial_pair_features(S, A)
    return data, Phi, lspi(data, Phi, mdp.gamma, A, throw=False)


def api_bound_margin(instance):
    r"""Approximate policy iteration's error bound, for LSPI (Lagoudakis & Parr 2003) with
    polynomial features :math:`(1, x, x^2)` per action, :math:`x = s/(S-1)` (their choice for
    the chain walk), on ``API_SAMPLES`` transitions of one trajectory of the uniformly random
    policy (their data: samples, not the model).

    The bound, derived here per iteration: for a policy :math:`\pi` with exact action values
    :math:`Q^\pi`, an estimate :math:`\hat Q` with :math:`\lVert\hat Q - Q^\pi\rVert_\infty
    \le \varepsilon` and :math:`\pi'` greedy for :math:`\hat Q` within :math:`\tau` (LSPI keeps
    the current action within ``64 u`` of the best), :math:`T_{\pi'}V^\pi \ge TV^\pi - 2\varepsilon
    - \tau \ge V^\pi - 2\varepsilon - \tau`, hence (i) :math:`V^{\pi'} \ge V^\pi -
    (2\varepsilon + \tau)/(1-\gamma)` state by state, and (ii) :math:`\lVert V^* -
    V^{\pi'}\rVert_\infty \le \gamma\lVert V^* - V^\pi\rVert_\infty + (2\varepsilon +
    \tau)/(1-\gamma)` (split :math:`V^* - V^{\pi'}` through :math:`T_{\pi^*}V^\pi` and
    :math:`T_{\pi'}V^\pi`, and use (i)); iterated, :math:`\limsup\lVert V^* - V^{\pi_k}\rVert
    \le 2\varepsilon/(1-\gamma)^2`, which with :math:`Q^* - Q^{\pi} = \gamma P(V^* - V^\pi)`
    is Lagoudakis & Parr's :math:`2\gamma\varepsilon/(1-\gamma)^2` for :math:`Q` (their
    Theorem 7.1, after Bertsekas & Tsitsiklis 1996, Prop. 6.2; its text was not read: the
    derivation above is what the claim rests on). The per-iteration form holds for *any*
    estimate, so it is checked exactly, at every iteration of the run, with
    :math:`\varepsilon_k = \lVert\Phi\theta_k - Q^{\pi_k}\rVert_\infty` measured against
    certified evaluations of the policies LSPI visited, :math:`\theta_k` the LSTDQ fit of
    :math:`\pi_k` on the data.

    Tolerance: the certified error :math:`b_k` of each :math:`V^{\pi_k}` and :math:`b^*` of
    :math:`V^*`: :math:`Q^{\pi_k}` from :math:`V^{\pi_k}` carries :math:`\gamma b_k`, so
    :math:`\varepsilon_k` is widened by it, and each side of (i), (ii) by the bounds it contains.
    These come from the references, not from LSPI. The bound holds for any estimate, and with
    these features the fit errors are of the size of the values (:math:`\varepsilon_k` about 1
    on rewards in [0, 1] at :math:`\gamma = 0.9`), so (i) and (ii) are sanity parts: loose, and
    an improvement step greedy for the *least* fitted value still meets them.

    (iii) The part that carries the weight, on Lagoudakis & Parr's 4-state chain walk (the
    strata put it in every budget): LSPI from ``API_RUNS`` further independent sample sets
    returns the optimal policy RRLL with probability at least 0.9, refuted when the
    Clopper–Pearson upper bound of the frequency (one-sided at the trial's level) is below
    0.9. Measured: 200 of 200 sample sets give RRLL; with the improvement step greedy for the
    least value, none does (the teeth test). The paper's own figure for this case was not
    read; nothing rests on it. Margin: the smallest of (i), (ii) as :math:`1 -
    \text{lhs}/(\text{rhs} + \text{tol})` over the iterations, and (iii) as :math:`u/0.9 -
    1`."""
    mdp = instance["mdp"]
    S, A, gamma = mdp.n_states, mdp.n_actions, mdp.gamma
    rng = np.random.default_rng(instance["seed"])
    data, Phi, result = _api_run(mdp, rng)
    exact = optimal_solution(mdp)
    scale = max(1.0, mdp.reward_bound) / (1 - gamma)
    tie = 64 * UNIT_ROUNDOFF
    policies = list(result.policies)
    monotone, contraction, epsilons = 1.0, 1.0, []
    for before, after in zip(policies[:-1], policies[1:], strict=True):
        fit = lstdq(data, Phi, gamma, before, throw=False)
        if not fit.success:
            raise RuntimeError(f"LSTDQ of a policy LSPI visited failed: {fit.message}")
        Q_hat = (Phi @ fit.theta).reshape(S, A)
        first, second = (mdp.evaluate(p, full_output=True) for p in (before, after))
        Q_pi = mdp.q_values(first.V)
        epsilon = float(np.abs(Q_hat - Q_pi).max()) + gamma * first.error_bound
        epsilons.append(epsilon)
        slack = (2 * epsilon + tie * max(1.0, float(np.abs(Q_hat).max()))) / (1 - gamma)
        drop = float((first.V - second.V).max())
        tol = first.error_bound + second.error_bound
        monotone = min(monotone, 1.0 - max(drop, 0.0) / (slack + tol))
        lhs = float((exact.V - second.V).max())
        rhs = gamma * float((exact.V - first.V).max()) + slack
        tol = exact.value_error_bound * (1 + gamma) + second.error_bound + gamma * first.error_bound
        contraction = min(contraction, 1.0 - max(lhs, 0.0) / (rhs + tol))
    parts = {"near_monotone": monotone, "contraction": contraction}
    found = None
    if instance["family"] == "chain-walk-4":
        found, Q = 0, mdp.q_values(exact.V)
        ties = 2 * gamma * exact.value_error_bound  # optimal actions within V*'s bound
        for _ in range(API_RUNS):
            policy = _api_run(mdp, rng)[2].policy
            found += bool((Q[np.arange(S), policy] >= Q.max(axis=1) - ties).all())
        _, upper = clopper_pearson(found, API_RUNS, 2 * instance["alpha"])
        parts["finds_the_optimal_policy"] = upper / API_SUCCESS - 1
    margin, parts = margin_parts(**parts)
    final = mdp.evaluate(result.policy)
    return Outcome(
        margin=margin,
        quantities={
            "family": instance["family"],
            "n_states": S,
            "iterations": result.iterations,
            "status": result.status.name,
            "largest_epsilon": max(epsilons) if epsilons else 0.0,
            "final_loss": float((exact.V - final).max()) / scale,
            "final_policy": "".join("LR"[a] for a in result.policy) if S <= 8 else "",
            "optimal_runs": found,
            "parts": parts,
        },
        tolerance=max(epsilons) if epsilons else 0.0,
        tolerance_note="measured fit errors; certified evaluations",
    )


TVR = "Tsitsiklis & Van Roy 1997"
_EVAL_SIZES = budgets({"max_states": 8}, {"max_states": 12}, {"max_states": 20})

CLAIMS = [
    Claim(
        id="bellman-policy-operator-contraction",
        title="The Bellman operator of a stochastic policy is a gamma-contraction in the sup norm",
        statement=r"\lVert T_\pi U - T_\pi V\rVert_\infty \le \gamma\lVert U - V\rVert_\infty",
        source="Puterman 1994",
        hypotheses="finite MDP, 0 <= gamma < 1, any stochastic policy",
        expect="holds",
        sample=sample_evaluation,
        evaluate=policy_operator_margin,
        trials=budgets(20, 200, 1000),
        strata=({"funnel_share": 1.0}, {"funnel_share": 0.0}),  # each family by trial index
        sizes=_EVAL_SIZES,
        margin_units="1 - excess / tolerance",
    ),
    Claim(
        id="projected-bellman-contraction-stationary-norm",
        title="The projected TD(lambda) operator contracts in the stationary D-norm",
        statement=r"\lVert\Pi_D T^{(\lambda)}J - \Pi_D T^{(\lambda)}J'\rVert_D \le "
        r"\tfrac{\gamma(1-\lambda)}{1-\gamma\lambda}\lVert J - J'\rVert_D",
        source=TVR,
        hypotheses="d the stationary distribution of P_pi (unique), features of full rank",
        expect="holds",
        sample=sample_evaluation,
        evaluate=stationary_contraction_margin,
        trials=budgets(20, 200, 1000),
        strata=({"funnel_share": 1.0}, {"funnel_share": 0.0}),  # each family by trial index
        sizes=_EVAL_SIZES,
        margin_units="1 - excess / tolerance",
    ),
    Claim(
        id="projected-bellman-contraction-infinity-norm",
        title="The projected Bellman operator need not be a sup-norm non-expansion",
        statement=r"\lVert\Pi_D T_\pi J - \Pi_D T_\pi J'\rVert_\infty \le "
        r"\lVert J - J'\rVert_\infty",
        source=TVR,
        hypotheses="drops the norm: the sup norm instead of the D-norm",
        expect="fails",
        sample=sample_infinity_expansion,
        evaluate=infinity_contraction_margin,
        trials=budgets(10, 60, 250),
        margin_units="1 - sup-norm expansion",
    ),
    Claim(
        id="td-fixed-point-bound",
        title="The TD(lambda) fixed point is within (1 - lambda gamma)/(1 - gamma) of the best fit",
        statement=r"\lVert\Phi\theta^* - V^\pi\rVert_D \le \tfrac{1-\lambda\gamma}{1-\gamma}"
        r"\lVert\Pi_D V^\pi - V^\pi\rVert_D",
        source=TVR,
        hypotheses="d the stationary distribution of P_pi, features of full rank",
        expect="holds",
        sample=sample_evaluation,
        evaluate=fixed_point_bound_margin,
        trials=budgets(20, 200, 1000),
        strata=({"funnel_share": 1.0}, {"funnel_share": 0.0}),  # each family by trial index
        sizes=_EVAL_SIZES,
        margin_units="the smaller of (rhs + slack - (lhs - slack)) / value scale and the "
        "fixed point's 1 - error / tolerance",
    ),
    Claim(
        id="td-matrix-positive-definite",
        title="Under the stationary weighting the TD(lambda) matrix is positive definite",
        statement=r"x^\top A x \ge \bigl(1 - \tfrac{\gamma(1-\lambda)}{1-\gamma\lambda}\bigr)"
        r"\lVert\Phi x\rVert_D^2",
        source=TVR,
        hypotheses="d the stationary distribution of P_pi, features of full rank",
        expect="holds",
        sample=sample_evaluation,
        evaluate=positive_definite_margin,
        trials=budgets(20, 200, 1000),
        strata=({"funnel_share": 1.0}, {"funnel_share": 0.0}),  # each family by trial index
        sizes=_EVAL_SIZES,
        margin_units="1 - shortfall / tolerance",
    ),
    Claim(
        id="lstd-equals-td-fixed-point",
        title="Expected LSTD solves the projected Bellman equation",
        statement=r"A\theta = b,\ A = \Phi^\top D(I - \gamma P)\Phi,\ b = \Phi^\top D r "
        r"\iff \Phi\theta = \Pi_D T_\pi\Phi\theta",
        source="Bradtke & Barto 1996; " + TVR,
        hypotheses="d the stationary distribution of P_pi, features of full rank",
        expect="holds",
        sample=sample_evaluation,
        evaluate=lstd_margin,
        trials=budgets(20, 200, 1000),
        strata=({"funnel_share": 1.0}, {"funnel_share": 0.0}),  # each family by trial index
        sizes=_EVAL_SIZES,
        margin_units="1 - error / tolerance",
    ),
    Claim(
        id="lstd-converges-at-root-n",
        title="Sampled LSTD converges to the TD fixed point at the rate n^(-1/2)",
        statement=r"\lVert\Phi(\theta_n - \theta^*)\rVert_D^2 \propto n^{-1}:\ "
        r"\operatorname{med}\,\hat\beta \in (-1.5, -0.5)",
        source="Bradtke & Barto 1996",
        hypotheses="one on-policy trajectory of an irreducible chain, features of full rank, "
        "lambda = 0, gamma <= 0.9",
        expect="holds",
        sample=sample_lstd_rate,
        evaluate=lstd_rate_margin,
        trials=budgets(1, 4, 20),
        level=TD_LEVEL,
        refutes="the order-statistic interval of the median fitted slope lies wholly above -0.5 "
        "or wholly below -1.5",
        margin_units="distance of the median slope's interval inside (-1.5, -0.5), / 0.5",
        report_columns=[("slope", "median_slope"), ("interval", "slope_interval")],
    ),
    Claim(
        id="off-policy-td-converges",
        title="Expected TD(0) under a non-stationary weighting diverges (theta -> 2 theta)",
        statement=r"\theta_{k+1} = \theta_k + \alpha\Phi^\top D(r + \gamma P\Phi\theta_k - "
        r"\Phi\theta_k) \text{ converges}",
        source=TVR + "; the two-state example derived in the module docstring",
        hypotheses="drops the stationary weighting: both states weighted equally, gamma > 5/6",
        expect="fails",
        sample=lambda rng: sample_two_theta(rng, above=True),
        evaluate=off_policy_margin,
        trials=budgets(10, 60, 250),
        margin_units="1 - |iteration factor|",
    ),
    Claim(
        id="off-policy-td-converges-below-five-sixths",
        title="On the theta -> 2 theta example expected TD(0) converges for gamma < 5/6",
        statement=r"|1 - \alpha(5 - 6\gamma)| < 1 \text{ for } \gamma < 5/6,\ "
        r"0 < \alpha < 2/(5 - 6\gamma)",
        source=TVR + "; the two-state example derived in the module docstring",
        hypotheses="both states weighted equally, gamma < 5/6, a small step",
        expect="holds",
        sample=lambda rng: sample_two_theta(rng, above=False),
        evaluate=off_policy_margin,
        trials=budgets(10, 60, 250),
        margin_units="1 - |iteration factor|",
    ),
    Claim(
        id="rlstd-equals-lstd",
        title="Recursive LSTD equals batch LSTD with the same prior",
        statement=r"\theta_{RLSTD} = (\text{prior}\cdot I + A)^{-1}b = \theta_{LSTD,\ ridge}",
        source="Bradtke & Barto 1996 (recursive least squares); Boyan 2002 (lambda)",
        hypotheses="one trajectory of a stochastic policy, linear features, prior > 0, every "
        "intermediate system nonsingular",
        expect="holds",
        sample=sample_recursive,
        evaluate=rlstd_margin,
        trials=budgets(20, 100, 400),
        margin_units="1 - |theta_rec - theta_batch|_2 / tolerance",
        report_columns=[("error", "error"), ("first order", "first_order")],
    ),
    Claim(
        id="td-lambda-converges",
        title="TD(lambda) with decreasing steps approaches the TD(lambda) fixed point",
        statement=r"\lVert\Phi(\theta_t - \theta^*_\lambda)\rVert_D \to 0:\ "
        r"\operatorname{med}(e_{256t}/e_t) < \sqrt{256^{-0.35}}",
        source=TVR + ", Theorem 1",
        hypotheses="on-policy trajectories of an irreducible chain, linear features of full "
        "rank, sum alpha = inf, sum alpha^2 < inf; within the budget: gamma <= 0.9 and the "
        "expected iteration leaves its transient by n/256",
        expect="holds",
        sample=sample_td_runs,
        evaluate=td_lambda_margin,
        trials=budgets(2, 6, 30),
        level=TD_LEVEL,
        refutes="the lower confidence bound of the median error ratio exceeds sqrt(256^-0.35)",
        margin_units="1 - l / tau, l the lower confidence bound of the median error ratio",
        report_columns=[("errors", "median_errors"), ("ratio bound", "ratio_lower_bound")],
    ),
    Claim(
        id="lspi-chain-walk-policy",
        title="LSPI with tabular features returns an optimal policy (RRLL on the chain walk)",
        statement=r"\pi_{LSPI} \in \arg\max_\pi V^\pi",
        source="Lagoudakis & Parr 2003",
        hypotheses="tabular features, exact LSTDQ data with full support",
        expect="holds",
        sample=sample_chain,
        evaluate=lspi_margin,
        trials=budgets(10, 60, 250),
        margin_units="(smallest advantage + tolerance) / value scale",
        report_columns=[
            ("polynomial features", "polynomial_policy"),
            ("polynomial optimal", "polynomial_optimal"),
        ],
        strata=tuple({"family": family} for family in CHAIN_FAMILIES),
    ),
    Claim(
        id="lspi-approximate-policy-iteration-bound",
        title="LSPI from samples with polynomial features obeys approximate PI's error bound",
        statement=r"\lVert V^* - V^{\pi_{k+1}}\rVert_\infty \le \gamma\lVert V^* - V^{\pi_k}"
        r"\rVert_\infty + \tfrac{2\varepsilon_k}{1-\gamma},\ "
        r"V^{\pi_{k+1}} \ge V^{\pi_k} - \tfrac{2\varepsilon_k}{1-\gamma}",
        source="Lagoudakis & Parr 2003 (Theorem 7.1); Bertsekas & Tsitsiklis 1996",
        hypotheses="any estimates Q_k with |Q_k - Q^{pi_k}| <= eps_k, each next policy greedy "
        "for Q_k; here LSTDQ on 5000 sampled transitions of the uniform policy, features "
        "(1, x, x^2) per action",
        expect="holds",
        sample=sample_sampled_chain,
        evaluate=api_bound_margin,
        trials=budgets(6, 60, 250),
        level=TD_LEVEL,
        refutes="on the 4-state chain walk, the Clopper-Pearson upper bound of the frequency "
        "of optimal policies over 20 sample sets is below 0.9",
        margin_units="smallest over iterations of 1 - lhs / (rhs + tolerance)",
        report_columns=[
            ("iterations", "iterations"),
            ("largest eps", "largest_epsilon"),
            ("final loss / scale", "final_loss"),
            ("policy", "final_policy"),
        ],
        strata=tuple({"family": family} for family in CHAIN_FAMILIES),
    ),
]
