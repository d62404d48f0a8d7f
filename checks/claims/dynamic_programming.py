r"""Claims on the Bellman operator and value iteration (standard results, derived here).

* ``bellman-operator-contraction``:
  :math:`\lVert TU - TV\rVert_\infty \le \gamma\lVert U - V\rVert_\infty`.
* ``value-iteration-stopping-rule``: Puterman (1994), Thm 6.3.1 — for value iteration and
  modified policy iteration (``k`` partial-evaluation sweeps), stopping when
  :math:`\lVert V_{k+1} - V_k\rVert_\infty < \varepsilon(1-\gamma)/(2\gamma)` gives
  :math:`\lVert V_{k+1} - V^*\rVert_\infty < \varepsilon/2` and an :math:`\varepsilon`-optimal
  greedy policy; the span rule of :mod:`solvers.dp` promises the same.
* ``greedy-policy-loss-bound``: Singh & Yee (1994), Williams & Baird (1993) —
  :math:`\lVert V^* - V^{\pi}\rVert_\infty \le 2\gamma\lVert V - V^*\rVert_\infty/(1-\gamma)` for
  :math:`\pi` greedy with respect to ``V``.

These are standard results derivable in a few lines; no number from the literature is used.
"""

from __future__ import annotations

import numpy as np

from checks.claim import Claim, Outcome, budgets
from checks.instances import random_finite_mdp
from checks.references import margin_parts, optimal_solution, promise_margin, value_scale, within
from solvers.dp import certify, modified_policy_iteration, policy_iteration
from theory.mdp import UNIT_ROUNDOFF, roundoff_bound

MANY_ACTIONS = (17, 24)  # beyond the 16 actions up to which row maxima take a column loop


def _draw_mdp(rng, max_states, max_actions, gammas=None, many_share=0.1):
    """A random model; with probability ``many_share`` (one in ten by default; the claims'
    strata set it to 1 or 0) it has 17 to 24 actions (the other row-maximum path)."""
    kwargs = {} if gammas is None else {"gammas": gammas}
    if rng.random() < many_share:
        return random_finite_mdp(
            rng,
            max_states=max_states,
            min_actions=MANY_ACTIONS[0],
            max_actions=MANY_ACTIONS[1],
            **kwargs,
        )
    return random_finite_mdp(rng, max_states=max_states, max_actions=max_actions, **kwargs)


def sample_value_pair(rng, max_states=12, max_actions=3, many_share=0.1):
    mdp = _draw_mdp(rng, max_states, max_actions, many_share=many_share)
    S = mdp.n_states
    scale = 10.0 ** rng.uniform(-3, 2)
    U = rng.normal(scale=scale, size=S)
    # Half the pairs differ by a constant plus noise: there the bound is nearly tight.
    if rng.random() < 0.5:
        V = U + rng.normal(scale=scale) + rng.normal(scale=1e-3 * scale, size=S)
    else:
        V = rng.normal(scale=scale, size=S)
    return {"mdp": mdp, "U": U, "V": V}


def contraction_margin(instance):
    r"""Margin :math:`1 - \lVert TU - TV\rVert_\infty / (\gamma\lVert U - V\rVert_\infty + \tau)`.

    Tolerance :math:`\tau`: each of :math:`TU, TV` is computed with a rounding error of at most
    :func:`theory.mdp.roundoff_bound` ``(k, R_max + (1+gamma) max(|U|, |V|))`` (dot products of
    length ``k``, the largest number of successors), and the two subtractions add
    :math:`u(\lVert TU\rVert + \lVert TV\rVert + \lVert U\rVert + \lVert V\rVert)`; the sum is
    :math:`\tau`. At :math:`\gamma = 0`, :math:`TU = TV = \max_a R` exactly, and the margin is 1.

    Second part, ``fixed_point``: the contraction's fixed point is :math:`V^*`,
    :math:`\lVert TV^* - V^*\rVert_\infty \le (1+\gamma)b + \tau^*` with :math:`V^*` from
    certified policy iteration (bound :math:`b`, held to its promise as a third part,
    :mod:`checks.references`) and :math:`\tau^*` the round-off of one application. An
    operator that is not :math:`T` can still contract (the second largest action value is as
    1-Lipschitz as the largest), so the first part alone does not see a wrong maximum; this
    part does, on every path of the row maximum (the strata put a model with 17-24 actions on
    every other trial).
    """
    mdp, U, V = instance["mdp"], instance["U"], instance["V"]
    TU, TV = mdp.bellman(U), mdp.bellman(V)
    lhs = float(np.abs(TU - TV).max())
    dist = float(np.abs(U - V).max())
    big = max(np.abs(U).max(), np.abs(V).max())
    u = UNIT_ROUNDOFF
    tau = 2 * roundoff_bound(mdp.max_successors, mdp.reward_bound + (1 + mdp.gamma) * big)
    tau += u * (np.abs(TU).max() + np.abs(TV).max() + 2 * big)
    rhs = mdp.gamma * dist
    if rhs + tau > 0:
        contraction = 1 - lhs / (rhs + tau)
    else:  # U = V, or gamma = 0 with every number exactly 0: TU = TV must hold exactly
        contraction = 1.0 if lhs == 0 else -1.0
    exact = optimal_solution(mdp)
    star = float(np.abs(exact.V).max())
    fixed_tol = (1 + mdp.gamma) * exact.value_error_bound + roundoff_bound(
        mdp.max_successors, mdp.reward_bound + (1 + mdp.gamma) * star
    )
    margin, parts = margin_parts(
        contraction=contraction,
        fixed_point=within(float(np.abs(mdp.bellman(exact.V) - exact.V).max()), fixed_tol),
        reference_promise=promise_margin(exact.value_error_bound, mdp),
    )
    return Outcome(
        margin=margin,
        quantities={
            "gamma": mdp.gamma,
            "n_states": mdp.n_states,
            "lhs": lhs,
            "rhs": rhs,
            "ratio": lhs / rhs if rhs > 0 else 0.0,
            "parts": parts,
        },
        tolerance=float(tau),
        tolerance_note="first-order round-off of two Bellman applications and subtractions",
    )


def sample_stopping_instance(rng, max_states=12, max_actions=3, many_share=0.1):
    """A model, a target accuracy, a stopping rule, and the number ``k`` of partial
    evaluation sweeps (0 is value iteration; modified PI promises the same)."""
    mdp = _draw_mdp(rng, max_states, max_actions, (0.5, 0.9, 0.95, 0.99), many_share)
    return {
        "mdp": mdp,
        "epsilon": float(10.0 ** rng.uniform(-8, -1)),
        "stopping": ["sup", "span"][int(rng.integers(2))],
        "k": int(rng.choice([0, 0, 5, 20])),
    }


def stopping_rule_margin(instance):
    r"""Check the promise of the stopping rule against an exact :math:`V^*`.

    :math:`V^*` comes from policy iteration with a certified bound :math:`b`. Measured:
    :math:`e_V = \lVert V_{VI} - V^*_{PI}\rVert_\infty` and
    :math:`e_\pi = \lVert V^{\pi_{VI}} - V^*_{PI}\rVert_\infty`, the latter with
    :math:`V^{\pi_{VI}}` from a certified linear solve (bound :math:`e`). The promise is
    :math:`e_V < \varepsilon/2` and :math:`e_\pi \le \varepsilon`; the measured errors may exceed
    the true ones by :math:`b` (and :math:`b + e`), so the margin is
    :math:`\min(1 - (e_V - b)/(\varepsilon/2),\ 1 - (e_\pi - b - e)/\varepsilon)`, and
    :math:`b` and :math:`e` are held to the references' promised accuracy
    (:mod:`checks.references`), so that a wrong reference cannot widen the test.
    """
    mdp, eps = instance["mdp"], instance["epsilon"]
    vi = modified_policy_iteration(
        mdp, k=instance.get("k", 0), tol=eps, stopping=instance["stopping"]
    )
    exact = policy_iteration(mdp)
    b = exact.value_error_bound
    e_V = float(np.abs(vi.V - exact.V).max())
    e_pi = float(np.abs(vi.V_policy - exact.V).max())
    margin, parts = margin_parts(
        value=1 - (e_V - b) / (eps / 2),
        policy=1 - (e_pi - b - vi.evaluation_error_bound) / eps,
        reference_promise=promise_margin(b, mdp),
        evaluation_promise=promise_margin(vi.evaluation_error_bound, mdp),
    )
    return Outcome(
        margin=margin,
        quantities={
            "gamma": mdp.gamma,
            "epsilon": eps,
            "stopping": instance["stopping"],
            "value_error": e_V,
            "policy_loss": e_pi,
            "iterations": vi.iterations,
            "margin_parts": parts,
        },
        tolerance=b,
        tolerance_note="certified error bound of the reference V* (policy iteration)",
    )


def sample_greedy_instance(rng, max_states=12, max_actions=3, many_share=0.1):
    mdp = _draw_mdp(rng, max_states, max_actions, (0.0, 0.5, 0.9, 0.95, 0.99), many_share)
    return {
        "mdp": mdp,
        "noise": float(10.0 ** rng.uniform(-4, 1)),
        "seed": int(rng.integers(2**31)),
    }


def greedy_loss_margin(instance):
    r"""Margin of the greedy-policy loss bound.


    ``V`` is :math:`V^*` plus uniform noise of the drawn size; :math:`\pi` is greedy for ``V``.
    The measured loss :math:`\ell` and distance :math:`d` use the reference :math:`V^*` of
    policy iteration (certified bound :math:`b`) and a certified evaluation of :math:`\pi`
    (bound :math:`e`), so the true loss is at least :math:`\ell - b - e` and the true right side
    at most :math:`2\gamma(d + b)/(1-\gamma)`. The statement is refuted only if the first exceeds
    the second. Margin: their difference over the value scale :math:`R_{max}/(1-\gamma)`
    (the right side is 0 at :math:`\gamma = 0`, where the greedy policy is optimal).
    ``ratio`` reports lhs/rhs: the bound is tight only for special constructions. :math:`b` and
    :math:`e` are held to the references' promised accuracy (:mod:`checks.references`).

    Part ``certificate_span_bound``: the bound :func:`solvers.dp.certify` reports for the same
    ``V``'s greedy policy, :math:`(\max\delta - \min\delta + 2\rho)/(1-\gamma)` with
    :math:`\delta = TV - V` and its round-off :math:`\rho`, is a theorem too: for
    :math:`\pi` greedy, :math:`T^\pi V = V + \delta \ge V + \min\delta`, so
    :math:`V^\pi \ge V + \min\delta/(1-\gamma)`, and :math:`V^* \le V + \max\delta/(1-\gamma)`.
    Refuted the same way (its policy's loss less the certified bounds above the reported bound).
    A noisy ``V`` makes the span large enough to be tested: a span computed as 0 (converged
    solvers give optimal greedy policies, where any bound holds) passed before.
    """
    mdp = instance["mdp"]
    exact = policy_iteration(mdp)
    rng = np.random.default_rng(instance["seed"])
    V = exact.V + rng.uniform(-1, 1, size=mdp.n_states) * instance["noise"]
    pi = mdp.greedy(V)
    ev = mdp.evaluate(pi, full_output=True)
    b = exact.value_error_bound
    loss = float(np.abs(exact.V - ev.V).max())
    d = float(np.abs(V - exact.V).max())
    one_minus = 1 - mdp.gamma
    rhs = 2 * mdp.gamma * d / one_minus
    rhs_high = 2 * mdp.gamma * (d + b) / one_minus
    lhs_low = loss - b - ev.error_bound
    cert = certify(mdp, V)
    cert_ev = (
        ev
        if np.array_equal(cert.greedy_policy, pi)
        else mdp.evaluate(cert.greedy_policy, full_output=True)
    )
    cert_loss_low = float(np.abs(exact.V - cert_ev.V).max()) - b - cert_ev.error_bound
    margin, parts = margin_parts(
        statement=(rhs_high - lhs_low) / value_scale(mdp),
        certificate_span_bound=(cert.greedy_policy_error_bound - cert_loss_low) / value_scale(mdp),
        reference_promise=promise_margin(b, mdp),
        evaluation_promise=promise_margin(ev.error_bound, mdp),
    )
    return Outcome(
        margin=margin,
        quantities={
            "gamma": mdp.gamma,
            "lhs": loss,
            "rhs": rhs,
            "ratio": loss / rhs if rhs > 0 else 0.0,
            "noise": instance["noise"],
            "margin_parts": parts,
        },
        tolerance=b + ev.error_bound,
        tolerance_note="certified bounds of V* and of the greedy policy's value",
    )


def _exact_solve_fractions(A, b):
    """``A x = b`` for ``Fraction`` entries, in exact rational arithmetic (Gaussian
    elimination with partial pivoting by magnitude): a reference with no round-off."""
    from fractions import Fraction

    n = len(b)
    M = [list(A[i]) + [b[i]] for i in range(n)]
    for col in range(n):
        pivot = max(range(col, n), key=lambda i: abs(M[i][col]))
        M[col], M[pivot] = M[pivot], M[col]
        for row in range(col + 1, n):
            factor = M[row][col] / M[col][col]
            if factor:
                M[row] = [x - factor * y for x, y in zip(M[row], M[col], strict=True)]
    x = [Fraction(0)] * n
    for row in reversed(range(n)):
        tail = sum(M[row][j] * x[j] for j in range(row + 1, n))
        x[row] = (M[row][n] - tail) / M[row][row]
    return x


EVALUATION_METHODS = ("direct", "iterative")


def sample_evaluation_instance(rng, max_states=8, method=None):
    """A small model with every action available, a deterministic or stochastic policy, and
    the evaluation's method (the claim's strata: the direct and the iterative solve)."""
    from checks.instances import random_mdp_with_every_action

    mdp = random_mdp_with_every_action(rng, max_states=max_states, gammas=(0.5, 0.9, 0.99, 0.999))
    S, A = mdp.n_states, mdp.n_actions
    if rng.random() < 0.5:
        pi = rng.integers(A, size=S)
    else:
        pi = rng.dirichlet(np.ones(A), size=S)
    drawn = str(rng.choice(list(EVALUATION_METHODS)))
    return {"mdp": mdp, "pi": pi, "method": drawn if method is None else method}


def evaluation_bound_margin(instance):
    r"""The certified policy evaluation (:meth:`theory.mdp.FiniteMDP.evaluate`, full output) is
    within its proven ``error_bound`` of the exact value :math:`(I - \gamma P_\pi)^{-1} r_\pi`,
    computed here in exact rational arithmetic from the floats of the model
    (:func:`_exact_solve_fractions`: no round-off at all), for the direct and the iterative
    solve (the strata). The bound is :math:`(\lVert\text{residual}\rVert_\infty +
    \rho)/(1-\gamma)` (:func:`theory.policy_system.solve_policy_system`: :math:`\lVert(I -
    \gamma P_\pi)^{-1}\rVert_\infty \le 1/(1-\gamma)`, :math:`\rho` the round-off of the
    computed residual); every claim that adds an evaluation's bound to a tolerance rests on it.
    The comparison itself is exact (the float values converted to fractions). Margin :math:`1 -
    \lVert V - V^\pi\rVert_\infty/\text{bound}`; the share of the bound used is reported (a
    bound that is valid but far too loose shows there, and in the reference-promise parts of the
    claims that use it). A factor of :math:`1/(1-\gamma)` dropped from the bound, or a round-off
    term too small, fails at :math:`\gamma` near 1 (the teeth test)."""
    from fractions import Fraction

    mdp, pi = instance["mdp"], instance["pi"]
    result = mdp.evaluate(pi, method=instance["method"], full_output=True)
    P = mdp.policy_matrix(pi).toarray()
    r = mdp.policy_reward(pi)
    S = mdp.n_states
    system = [
        [Fraction(int(i == j)) - Fraction(mdp.gamma) * Fraction(float(P[i, j])) for j in range(S)]
        for i in range(S)
    ]
    exact = _exact_solve_fractions(system, [Fraction(float(x)) for x in r])
    error = max(float(abs(Fraction(float(v)) - x)) for v, x in zip(result.V, exact, strict=True))
    bound = result.error_bound
    return Outcome(
        margin=within(error, bound),
        quantities={
            "n_states": S,
            "gamma": mdp.gamma,
            "method": result.method,
            "error": error,
            "bound": bound,
            "share_of_bound": error / bound if bound > 0 else 0.0,
        },
        tolerance=bound,
        tolerance_note="the evaluation's own proven bound, against an exact rational solve",
    )


CLAIMS = [
    Claim(
        id="policy-evaluation-bound-covers-exact-value",
        title="A certified policy evaluation is within its bound of the exact value",
        statement=r"\lVert V - (I - \gamma P_\pi)^{-1}r_\pi\rVert_\infty \le "
        r"\frac{\lVert (I - \gamma P_\pi)V - r_\pi\rVert_\infty + \rho}{1-\gamma}",
        source="Puterman 1994 (the Neumann series bound of (I - gamma P)^-1)",
        hypotheses="finite MDP, 0 <= gamma < 1, any policy; direct or iterative solve",
        expect="holds",
        sample=sample_evaluation_instance,
        evaluate=evaluation_bound_margin,
        trials=budgets(12, 100, 1000),
        strata=tuple({"method": method} for method in EVALUATION_METHODS),
        margin_units="1 - exact error / certified bound",
        report_columns=[("share of the bound", "share_of_bound")],
    ),
    Claim(
        id="bellman-operator-contraction",
        title="The Bellman operator is a gamma-contraction in the sup norm",
        statement=r"\lVert TU - TV\rVert_\infty \le \gamma \lVert U - V\rVert_\infty",
        source="Puterman 1994, Prop. 6.2.4; CS 287 Lecture 20 (RL summary)",
        hypotheses="finite MDP, 0 <= gamma < 1, U and V bounded",
        expect="holds",
        sample=sample_value_pair,
        evaluate=contraction_margin,
        trials=budgets(60, 500, 5000),
        strata=({"many_share": 1.0}, {"many_share": 0.0}),  # both row-maximum paths
        sizes=budgets(
            {"max_states": 12}, {"max_states": 40}, {"max_states": 100, "max_actions": 5}
        ),
        margin_units="1 - lhs / (rhs + round-off), dimensionless",
    ),
    Claim(
        id="value-iteration-stopping-rule",
        title="Value iteration's stopping rule delivers the promised accuracy",
        statement=(
            r"\lVert V_{k+1} - V_k\rVert_\infty < \tfrac{\varepsilon(1-\gamma)}{2\gamma}"
            r" \Rightarrow \lVert V_{k+1} - V^*\rVert_\infty < \tfrac{\varepsilon}{2},\ "
            r"\lVert V^{\pi_{k+1}} - V^*\rVert_\infty \le \varepsilon"
        ),
        source="Puterman 1994, Thm 6.3.1; MacQueen 1966 (span rule)",
        hypotheses="finite MDP, 0 < gamma < 1, epsilon > 0",
        expect="holds",
        sample=sample_stopping_instance,
        evaluate=stopping_rule_margin,
        trials=budgets(30, 300, 3000),
        strata=({"many_share": 1.0}, {"many_share": 0.0}),  # both row-maximum paths
        sizes=budgets(
            {"max_states": 12}, {"max_states": 40}, {"max_states": 100, "max_actions": 5}
        ),
        margin_units="min of 1 - error / promised accuracy (value and policy)",
    ),
    Claim(
        id="greedy-policy-loss-bound",
        title="A greedy policy loses at most 2 gamma / (1 - gamma) times the value error",
        statement=(
            r"\lVert V^* - V^{\mathrm{greedy}(V)}\rVert_\infty \le "
            r"\tfrac{2\gamma}{1-\gamma}\lVert V - V^*\rVert_\infty"
        ),
        source="Singh & Yee 1994, Machine Learning 16; Williams & Baird 1993",
        hypotheses="finite MDP, 0 <= gamma < 1, any bounded V",
        expect="holds",
        sample=sample_greedy_instance,
        evaluate=greedy_loss_margin,
        trials=budgets(40, 400, 4000),
        strata=({"many_share": 1.0}, {"many_share": 0.0}),  # both row-maximum paths
        sizes=budgets(
            {"max_states": 12}, {"max_states": 40}, {"max_states": 100, "max_actions": 5}
        ),
        margin_units="(rhs - lhs - tolerances) / (R_max / (1 - gamma))",
    ),
]
