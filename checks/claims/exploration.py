r"""Claims on model-based exploration (Kearns & Singh 2002; Brafman & Tennenholtz 2002): the
simulation lemma, the concentration of an empirical model, and R-max's optimism.

What was checked against the sources: nothing numerical rests on the papers' own statements.
Kearns & Singh's simulation lemma (an α-approximation of every transition probability and
reward moves every T-step value by at most ε, with α polynomial in ε/(N T G_max)) carries
constants given only up to O(·); the claims test instead the exact identity and the
infinite-horizon bound derived in :mod:`theory.exploration`, of which it is the finite-horizon
bookkeeping. The L1 concentration bound is derived there too (a union bound over subsets and
Hoeffding's inequality; the form of Weissman et al.'s inequality, whose report was not read).
"""

from __future__ import annotations

import math

import numpy as np

from checks.claim import Claim, Outcome, budgets
from checks.instances import random_finite_mdp, random_mdp_with_every_action
from checks.references import margin_parts, optimal_solution, runs_for_level, within
from solvers.exploration import MODES, e3, e3_defaults, greedy_non_optimal_steps, r_max
from solvers.learning import q_learning
from theory.bounds import clopper_pearson
from theory.examples import combination_lock, distant_reward_chain, river_swim
from theory.exploration import l1_deviation_bound, simulation_lemma
from theory.mdp import FiniteMDP
from theory.numerics import UNIT_ROUNDOFF

LEVEL = 1e-3


def _perturbed(rng, mdp, reward_scale, transition_share):
    """``mdp`` with rewards moved by up to ``reward_scale`` and each transition row mixed
    with a random distribution of weight up to ``transition_share``."""
    S, A = mdp.n_states, mdp.n_actions
    P = mdp.P.toarray().reshape(S, A, S).transpose(1, 0, 2)
    Q = rng.dirichlet(np.ones(S), size=(A, S))
    share = rng.uniform(0, transition_share, size=(A, S, 1))
    R = mdp.R + rng.uniform(-reward_scale, reward_scale, size=mdp.R.shape)
    return FiniteMDP.from_dense((1 - share) * P + share * Q, R, mdp.gamma)


def _absorbing(rng, S, A, gamma):
    """Every action of every state leads to state 0, which is absorbing: the chain of any
    policy is a single absorbing state."""
    P = np.zeros((A, S, S))
    P[:, :, 0] = 1.0
    return FiniteMDP.from_dense(P, rng.normal(size=(S, A)), gamma)


def _two_level(rng, S, A, gamma):
    r"""A model ``M'`` whose every row is the same distribution on states 0 (low) and 1 (high),
    with rewards between theirs and equal across actions, so that every state's value lies in
    :math:`[V'(0), V'(1)]` whatever the policy; and ``M``, every row moving
    :math:`\varepsilon_P/2` of its mass from the low state to the high one and every reward
    raised by :math:`\varepsilon_R > 0`. Then :math:`(R - R') + \gamma(P - P')V' =
    \varepsilon_R + \gamma\varepsilon_P\,\mathrm{span}(V')/2` in every state, and
    :math:`V - V'` is that constant over :math:`1 - \gamma`: the bound, attained with its
    transition term."""
    low, high = sorted(rng.uniform(-1, 1, size=2))
    r_state = np.concatenate([[low, high], rng.uniform(low, high, size=S - 2)])
    q_low = float(rng.uniform(0.3, 0.9))
    epsilon_P = float(rng.uniform(0.05, 0.5))
    epsilon_R = float(rng.uniform(0.01, 0.5))

    def model(q_low, shift):
        P = np.zeros((A, S, S))
        P[:, :, 0], P[:, :, 1] = q_low, 1.0 - q_low
        return FiniteMDP.from_dense(P, np.repeat(r_state[:, None] + shift, A, axis=1), gamma)

    return model(q_low - epsilon_P / 2, epsilon_R), model(q_low, 0.0)


PERTURBATION_FAMILIES = ("tight", "tight-transitions", "random")


def sample_perturbation(rng, max_states=12, family=None):
    """A random MDP and a perturbation of it (rewards and transitions), or one of the tight
    families: ``tight`` (an absorbing chain with every reward shifted by the same amount) and
    ``tight-transitions`` (:func:`_two_level`), and a stochastic policy. ``family`` None draws
    one: tight and tight-transitions a quarter each."""
    if family is None:
        family = PERTURBATION_FAMILIES[int(rng.choice(3, p=[0.25, 0.25, 0.5]))]
    if family == "tight":
        S, A = int(rng.integers(2, max_states + 1)), int(rng.integers(1, 4))
        mdp = _absorbing(rng, S, A, float(rng.choice([0.5, 0.9, 0.99])))
        shift = float(rng.uniform(-1, 1))
        other = FiniteMDP(mdp.P, mdp.R + shift, mdp.gamma)
    elif family == "tight-transitions":
        S, A = int(rng.integers(2, max_states + 1)), int(rng.integers(1, 4))
        mdp, other = _two_level(rng, S, A, float(rng.choice([0.5, 0.9, 0.99])))
    else:
        for _ in range(100):
            mdp = random_finite_mdp(rng, min_states=2, max_states=max_states)
            if mdp.all_available and mdp.gamma < 1:
                break
        scale = float(rng.choice([1e-3, 0.1, 1.0]))
        other = _perturbed(rng, mdp, scale, float(rng.choice([0.0, 0.01, 0.3])))
    pi = rng.random((mdp.n_states, mdp.n_actions)) + 0.05
    return {
        "family": family,
        "mdp": mdp,
        "other": other,
        "pi": pi / pi.sum(axis=1, keepdims=True),
    }


def simulation_lemma_margin(instance):
    r"""For a stochastic policy on :math:`M` and a perturbation :math:`M'`: (a) the exact form
    :math:`V - V' = (I-\gamma P^\pi)^{-1}[(R^\pi - R'^\pi) + \gamma(P^\pi - P'^\pi)V']`, the left
    side from two certified policy evaluations, the right from a third certified solve;
    (b) :math:`\lVert V - V'\rVert_\infty \le (\varepsilon_R + \gamma\varepsilon_P\,\mathrm{span}
    (V')/2)/(1-\gamma)`; and, on the two tight families (c) the bound is attained:
    :math:`\lVert V - V'\rVert_\infty` equals it. On ``tight`` (every policy's chain is one
    absorbing state, every reward shifted by :math:`\varepsilon_R`) only the reward term is
    nonzero; on ``tight-transitions`` (:func:`_two_level`) both are, so a bound with its
    discount, its half or its span miscomputed is not attained.

    Tolerances: the proven error bounds of the three solves, the round-off of the right-hand
    side (rows of :math:`k` entries: :math:`(k+3)u` times its absolute size) and the error of
    :math:`V'` carried through :math:`\gamma(P - P')` and through the span in the bound
    (``theory.exploration.SimulationLemma``). Margin: the smallest of the parts."""
    lemma = simulation_lemma(instance["mdp"], instance["other"], instance["pi"])
    gap = float(np.abs(lemma.difference - lemma.identity).max())
    identity_tol = lemma.difference_error + lemma.identity_error
    size = float(np.abs(lemma.difference).max())
    excess = max(0.0, size - lemma.bound)
    bound_tol = lemma.difference_error + lemma.bound_error
    parts = {
        "exact_form": within(gap, identity_tol),
        "bound": within(excess, bound_tol),
    }
    if instance["family"] in ("tight", "tight-transitions"):
        parts["attained"] = within(abs(size - lemma.bound), bound_tol)
    margin, parts = margin_parts(**parts)
    return Outcome(
        margin=margin,
        quantities={
            "family": instance["family"],
            "n_states": instance["mdp"].n_states,
            "epsilon_R": lemma.epsilon_R,
            "epsilon_P": lemma.epsilon_P,
            "difference": size,
            "bound": lemma.bound,
            "tightness": size / lemma.bound if lemma.bound > 0 else 1.0,
            "margin_parts": parts,
        },
        tolerance=max(identity_tol, bound_tol),
        tolerance_note="certified solves, right-hand side round-off, V' error through the bound",
    )


def sample_concentration(rng, alpha=LEVEL, draws=4000):
    """A distribution on k outcomes (Dirichlet, sometimes with tiny masses), a sample size, a
    confidence, the number of repetitions, their seed and the trial's level."""
    k = int(rng.integers(2, 9))
    concentration = float(rng.choice([0.2, 1.0, 10.0]))
    p = rng.dirichlet(np.full(k, concentration))
    return {
        "p": p,
        "n": int(rng.choice([5, 20, 100, 1000])),
        "delta": float(rng.choice([0.05, 0.2, 0.5])),
        "draws": draws,
        "seed": int(rng.integers(2**31)),
        "alpha": alpha,
    }


def concentration_margin(instance):
    r"""After :math:`n` draws from :math:`p` on :math:`k` outcomes, :math:`\lVert\hat p -
    p\rVert_1 \le \varepsilon(n, \delta) = \sqrt{(2/n)\ln((2^k-2)/\delta)}` with probability at
    least :math:`1 - \delta` (:func:`theory.exploration.l1_deviation_bound`). Decided over 4000
    independent empirical distributions: the number :math:`v` that violate it is
    :math:`\mathrm{Bin}(4000, q)` with :math:`q \le \delta` if the statement holds; the
    Clopper–Pearson lower bound :math:`\ell` on :math:`q` at the trial's level (the claim's
    :math:`10^{-3}` split over its trials) exceeds :math:`\delta` with at most that probability.
    Margin :math:`(\delta - \ell)/\delta`.

    What it can catch: the bound (Weissman et al.'s, through a union over the :math:`2^k - 2`
    nontrivial events) is loose, with violation rates far below :math:`\delta` and margins near
    0.9 or above; a radius that is too *small* by a constant factor shows, as the teeth test's
    exponent :math:`2n\varepsilon^2` in place of :math:`n\varepsilon^2/2` (half the radius:
    violation rates near 1); a radius too large, or a bound that is merely loose, cannot fail
    an upper bound and is not what this claim checks."""
    rng = np.random.default_rng(instance["seed"])
    p, n, delta = instance["p"], instance["n"], instance["delta"]
    counts = rng.multinomial(n, p, size=instance["draws"])
    deviation = np.abs(counts / n - p).sum(axis=1)
    epsilon = l1_deviation_bound(n, p.size, delta)
    violations = int((deviation > epsilon).sum())
    lower, _ = clopper_pearson(violations, instance["draws"], 2 * instance["alpha"])
    return Outcome(
        margin=(delta - lower) / delta,
        quantities={
            "k": int(p.size),
            "n": n,
            "delta": delta,
            "epsilon": epsilon,
            "violation_rate": violations / instance["draws"],
            "lower_bound": lower,
        },
        tolerance=delta,
        tolerance_note="Clopper-Pearson lower bound on the violation probability at the "
        "trial's level",
    )


def sample_rmax_run(rng, max_states=8, steps=2000):
    """A small random MDP (every action available), R-max's threshold ``m``, its optimistic
    reward (the largest reward, or twice the largest absolute one), a start and a seed."""
    mdp = random_mdp_with_every_action(
        rng, min_states=3, max_states=max_states, min_actions=2, gammas=(0.5, 0.9)
    )
    largest = float(mdp.R.max())
    return {
        "mdp": mdp,
        "m": int(rng.choice([1, 5, 20])),
        "r_max": largest if rng.random() < 0.5 else 2 * float(np.abs(mdp.R).max()) + 1,
        "steps": steps,
        "start": int(rng.integers(mdp.n_states)),
        "seed": int(rng.integers(2**31)),
    }


def rmax_optimism_margin(instance):
    r"""At every re-plan of an R-max run (so at every step: the policy changes only there):
    (a) the R-max model with the true transitions on the known pairs, :math:`\tilde M`, is
    optimistic, :math:`V^*_{\tilde M} \ge V^*` (exact: every unknown pair is worth
    :math:`R_{max}/(1-\gamma) \ge Q^*`); (b) the agent's model :math:`\hat M`, whose known pairs
    are estimated from ``m`` samples, is optimistic up to the simulation lemma's slack,
    :math:`V^*_{\hat M} \ge V^* - \gamma\varepsilon_P\,\mathrm{span}(V^*_{\tilde M})/(2(1-\gamma))`
    (``solvers.exploration``), with :math:`\varepsilon_P` computed here from the rows the
    plan was made with (``RMaxPlan.estimated_rows``); (c) those rows are distributions (sums
    within :math:`2Su` of 1, no negative entry) and the plan's reported ``epsilon_P`` equals
    the one computed here within :math:`4Su` (two sums of :math:`S` terms). An earlier version
    took :math:`\varepsilon_P` from the plan: an error of normalisation in it widened the
    slack and held. Tolerance: the certified bounds of the plans' solves and of :math:`V^*`.
    Margin: the smaller over the plans of :math:`1 - \text{deficit}/\text{tol}` for each
    part."""
    mdp = instance["mdp"]
    trace = r_max(
        mdp,
        steps=instance["steps"],
        rng=np.random.default_rng(instance["seed"]),
        m=instance["m"],
        r_max=instance["r_max"],
        start=instance["start"],
    )
    exact = optimal_solution(mdp)
    worst_exact, worst_estimated = 0.0, 0.0
    worst_rows, worst_reported = 0.0, 0.0
    tol = 0.0
    S, true_P, u = mdp.n_states, mdp.P.toarray(), UNIT_ROUNDOFF
    for plan in trace.plans:
        plan_tol = plan.error_bound + exact.value_error_bound
        rows = plan.estimated_rows
        # the slack from the rows the plan was made with, not from the solver's epsilon_P
        absorbing = np.abs(rows[:, S:]).sum(axis=1)
        errors = np.abs(rows[:, :S] - true_P[plan.known_pairs]).sum(axis=1) + absorbing
        epsilon_P = float(errors.max(initial=0.0))
        row_sum_error = np.abs(rows.sum(axis=1) - 1.0).max(initial=0.0)
        worst_rows = max(worst_rows, max(row_sum_error, -rows.min(initial=0.0)) / (2 * S * u))
        worst_reported = max(worst_reported, abs(plan.epsilon_P - epsilon_P) / (4 * S * u))
        slack = mdp.gamma * epsilon_P * plan.span / (2 * (1 - mdp.gamma))
        exact_deficit = max(0.0, float((exact.V - plan.V_true_known).max()))
        estimated_deficit = max(0.0, float((exact.V - plan.V).max()) - slack)
        worst_exact = max(worst_exact, exact_deficit / plan_tol)
        worst_estimated = max(worst_estimated, estimated_deficit / plan_tol)
        tol = max(tol, plan_tol)
    margin, parts = margin_parts(
        true_known_pairs=1.0 - worst_exact,
        estimated_known_pairs=1.0 - worst_estimated,
        rows_are_distributions=1.0 - worst_rows,
        reported_epsilon_P=1.0 - worst_reported,
    )
    return Outcome(
        margin=margin,
        quantities={
            "n_states": mdp.n_states,
            "m": instance["m"],
            "plans": len(trace.plans),
            "known_at_end": int(trace.known[-1]),
            "non_optimal_steps": trace.non_optimal_steps,
            "margin_parts": parts,
        },
        tolerance=tol,
        tolerance_note="certified bounds of every plan's solves and of V*",
    )


def _nonnegative(mdp):
    """``mdp`` with its rewards shifted and scaled into [0, 1] (E³'s setting)."""
    low, high = float(mdp.R.min()), float(mdp.R.max())
    return FiniteMDP(mdp.P, (mdp.R - low) / max(high - low, 1e-12), mdp.gamma)


E3_FAMILIES = ("chain", "lock", "river", "random")


def sample_e3_run(rng, family=None):
    """An E³ run's instance: a deterministic distant-reward chain or combination lock (exact
    models after one sample, ``m`` 1 or 2), or a stochastic one, RiverSwim or a random MDP with
    rewards in [0, 1] (``m`` 10 or 30), with E³'s default horizon and threshold for
    ε = 0.1, a start and a seed; the step budget covers E³'s own bound on its exploration
    (:func:`e3_margin`), three times over for the stochastic families. ``family`` (the claim's
    strata) fixes the family; drawn at random when None."""
    drawn = str(rng.choice(list(E3_FAMILIES)))
    family = drawn if family is None else family  # the stratum; drawn all the same
    if family == "chain":
        n = int(rng.integers(3, 13))
        mdp = distant_reward_chain(n, small=0.05, gamma=float(rng.choice([0.9, 0.95])))
    elif family == "lock":
        n, A = int(rng.integers(2, 11)), int(rng.integers(2, 4))
        mdp = combination_lock(n, n_actions=A, combination=rng.integers(A, size=n))
    elif family == "river":
        mdp = river_swim(int(rng.integers(4, 9)))
    else:
        mdp = _nonnegative(
            random_mdp_with_every_action(
                rng, min_states=3, max_states=8, min_actions=2, gammas=(0.5, 0.9)
            )
        )
    deterministic = family in ("chain", "lock")
    m = int(rng.choice([1, 2] if deterministic else [10, 30]))
    horizon, _ = e3_defaults(mdp, epsilon=E3_EPSILON)
    pairs = mdp.n_states * mdp.n_actions * m
    steps = (pairs + horizon * (pairs + 1)) * (1 if deterministic else 3) + 500
    return {
        "family": family,
        "deterministic": deterministic,
        "mdp": mdp,
        "m": m,
        "steps": int(steps),
        "start": 0 if family != "random" else int(rng.integers(mdp.n_states)),
        "seed": int(rng.integers(2**31)),
    }


E3_EPSILON = 0.1


def _count_within(count, bound):
    """An exact count against its bound: 1 when within it (the wandering bound is attained
    whenever every state becomes known, so a share-of-the-bound margin would read 0 on every
    such run), else minus the excess as a share of the bound."""
    return 1.0 if count <= bound else -(count - bound) / bound


def e3_margin(instance):
    r"""One E³ run (``solvers.exploration.e3``, audited), checked against the true model at
    every plan and every step. With :math:`G = R_{max}/(1-\gamma)`, horizon :math:`T`,
    threshold :math:`\alpha` (the defaults for :math:`\varepsilon = 0.1`: :math:`G(\alpha +
    \gamma^{T+1}) \le \varepsilon`) and :math:`\eta` a plan's largest L1 error on the known
    pairs (the true model is known to the check, never to the agent):

    (a) *explore or exploit*, in the true models of every plan and at every known state:
    :math:`V^*(s) \le V^*_{M_K}(s) + G\,(p^*_T(s) + \gamma^{T+1})` (the lemma of
    ``solvers.exploration``, derived there in discounted form; Kearns & Singh's statement is
    for :math:`T`-step returns with O(·) constants, and was not read: nothing here rests on
    it);

    (b) *balanced wandering is bounded*: at most :math:`SAm` wandering steps, each adds a
    sample to a pair with fewer than ``m`` (attained whenever every state becomes known); on
    the deterministic families also at most :math:`T` exploring steps per escape,
    :math:`T\,(\text{wander} + 1)` in all (an exact model escapes with probability 0 or 1),
    so the run ends exploiting;

    (c) *exploiting is near-optimal*: at every exploiting step, the exploitation policy's true
    value, counting nothing after leaving the known set, satisfies :math:`V^{\hat\pi}_{M_K}(s)
    \ge V^*(s) - \beta` with :math:`\beta = G(\alpha + T\eta/2 + \gamma^{T+1}) +
    \gamma\eta\,[\mathrm{span}(\hat V) + \mathrm{span}(V^*_{M_K})]/(2(1-\gamma))`: the
    decision rule :math:`\hat p_T(s) < \alpha`, the escape probabilities' finite-horizon
    simulation lemma, the simulation lemma twice (the estimated optimum against the true
    policy, the true optimum against the estimated one) and (a). :math:`\beta` comes from the
    rule's threshold and the model's error, not from the policy under test; on the
    deterministic families :math:`\eta = 0` and :math:`\beta \le \varepsilon`. On the
    stochastic ones, with ``m`` of 10 or 30, :math:`\beta` is often above :math:`V^*` (the
    simulation lemma is loose), which the quantities report.

    Which part carries the weight where. On the deterministic families (c) is the sharp one:
    the exploitation policy of an exact known model is optimal in :math:`M_K`, its loss is 0
    and the part reads 1, while a policy that is not (the teeth test plants "always the first
    action") loses up to 190 times :math:`\beta`; (b) is exact there too. On the stochastic
    families (c) is a sanity part, vacuous when :math:`\beta` exceeds the values' range (median
    540 on RiverSwim), and (a) and (b) carry the weight; the claim's strata put each family in
    every budget, the quick one included.

    Tolerances: the certified bounds of :math:`V^*` and of the plans' solves, the round-off of
    the direct evaluation of :math:`\hat\pi` (condition :math:`(1+\gamma)/(1-\gamma)` times
    :math:`(K+2)u\,G`) and of the :math:`T` backward steps (:math:`4TuG`). Margin: the smallest
    part: (a) and (c) as 1 minus the share of the bound that the run used, :math:`1 -
    \text{loss}/(\text{allowed} + \text{tol})`; (b) 1 within its bound, else minus the excess
    as a share of it."""
    mdp, m = instance["mdp"], instance["m"]
    trace = e3(
        mdp,
        steps=instance["steps"],
        rng=np.random.default_rng(instance["seed"]),
        m=m,
        start=instance["start"],
        epsilon=E3_EPSILON,
    )
    exact = optimal_solution(mdp)
    gamma, T, alpha = mdp.gamma, trace.horizon, trace.escape_threshold
    G = trace.r_max / (1 - gamma)
    u = np.finfo(float).eps
    S, A = mdp.n_states, mdp.n_actions
    lemma_part, lemma_tol = 1.0, 0.0
    for plan in trace.plans:
        tol = exact.value_error_bound + plan.error_bound + 4 * T * u * G
        loss = exact.V[plan.states] - plan.V_true
        allowed = G * (plan.escape_true + gamma ** (T + 1)) + tol
        lemma_part = min(lemma_part, float((1 - np.maximum(loss, 0) / allowed).min()))
        lemma_tol = max(lemma_tol, tol)
    counts = trace.mode_counts()
    parts = {
        "explore_or_exploit": lemma_part,
        "wandering": _count_within(counts["wander"], S * A * m),
    }
    if instance["deterministic"]:
        parts["exploring"] = _count_within(counts["explore"], T * (counts["wander"] + 1))
    exploiting = np.flatnonzero(trace.modes == MODES.index("exploit"))
    starts = np.array([plan.step for plan in trace.plans])
    in_force = np.searchsorted(starts, exploiting, side="right") - 1
    exploit_part, exploit_tol, betas = 1.0, 0.0, []
    for index in np.unique(in_force):
        plan = trace.plans[index]
        visited = np.unique(trace.states[exploiting[in_force == index]])
        k = np.searchsorted(plan.states, visited)
        eta = plan.epsilon_P
        spans = np.ptp(np.append(plan.V, 0.0)) + np.ptp(np.append(plan.V_true, 0.0))
        beta = G * (alpha + T * eta / 2 + gamma ** (T + 1)) + gamma * eta * spans / (
            2 * (1 - gamma)
        )
        betas.append(beta)
        loss = np.maximum(exact.V[visited] - plan.V_policy_true[k], 0)
        tol = (
            exact.value_error_bound
            + plan.error_bound
            + (1 + gamma) / (1 - gamma) * (plan.states.size + 2) * u * G
        )
        exploit_part = min(exploit_part, float((1 - loss / (beta + tol)).min()))
        exploit_tol = max(exploit_tol, tol)
    parts["exploiting"] = exploit_part
    margin, parts = margin_parts(**parts)
    return Outcome(
        margin=margin,
        quantities={
            "family": instance["family"],
            "n_states": S,
            "m": m,
            "horizon": T,
            "escape_threshold": alpha,
            "steps": instance["steps"],
            "plans": len(trace.plans),
            **{f"{mode}_steps": counts[mode] for mode in MODES},
            "last_exploration_step": trace.last_exploration_step,
            "final_epsilon_optimal": bool(trace.optimal[-1]),
            "non_optimal_steps": trace.non_optimal_steps,
            "final_epsilon_P": trace.plans[-1].epsilon_P if trace.plans else 0.0,
            "final_beta": betas[-1] if betas else None,
            "margin_parts": parts,
        },
        tolerance=max(lemma_tol, exploit_tol),
        tolerance_note="certified bounds of V* and of the plans; evaluation and backward-"
        "induction round-off",
    )


def e3_tables(records):
    """Per instance family: how often E³'s final step was ε-optimal, with its Clopper–Pearson
    interval (the frequency over seeds), and the median wandering and exploring steps."""
    from checks.latex import environment

    by_family = {}
    for record in records:
        if record.get("outcome"):
            q = record["outcome"]["quantities"]
            by_family.setdefault(q["family"], []).append(q)
    rows = []
    for family in sorted(by_family):
        runs = by_family[family]
        good = sum(bool(q["final_epsilon_optimal"]) for q in runs)
        lower, upper = clopper_pearson(good, len(runs), 0.05)
        rows.append(
            {
                "family": family,
                "runs": len(runs),
                "share": format(good / len(runs), ".2f"),
                "lower": format(lower, ".2f"),
                "upper": format(upper, ".2f"),
                "wander": format(np.median([q["wander_steps"] for q in runs]), ".0f"),
                "explore": format(np.median([q["explore_steps"] for q in runs]), ".0f"),
            }
        )
    if not rows:
        return []
    text = environment().get_template("e3-frequencies.tex.j2").render(rows=rows)
    return [("e3-frequencies", text)]


SAMPLE_COMPLEXITY_LENGTHS = (4, 8, 12, 16, 20)
SAMPLE_COMPLEXITY_EPSILON = 0.1


def sample_sample_complexity(rng, alpha=LEVEL, runs=16):
    """A sweep over RiverSwim lengths: ``runs`` seeds per length and algorithm (at least as
    many as the trial's level needs), the known threshold ``m`` (20 or 30), a budget of
    :math:`5mn^2` steps, and a small ``m`` (5) whose runs at the middle length are
    reported."""
    m = int(rng.choice([20, 30]))
    runs = runs_for_level(runs, _complexity_bound_level(alpha, len(SAMPLE_COMPLEXITY_LENGTHS)))
    return {
        "lengths": list(SAMPLE_COMPLEXITY_LENGTHS),
        "runs": runs,
        "m": m,
        "small_m": 5,
        "seeds": rng.integers(2**63, size=runs).tolist(),
        "alpha": alpha,
    }


def _complexity_bound_level(alpha, n_lengths):
    """The level of each of the trial's one-sided bounds: two algorithms, one per length."""
    return alpha / (2 * n_lengths)


def _complexity_budget(m, n):
    return 5 * m * n * n


def sample_complexity_margin(instance):
    r"""R-max and E³ on RiverSwim of length :math:`n = 4, 8, \dots, 20` (``theory.examples.
    river_swim``; its drift of 0.3 states per step against the current makes the far end
    reachable in :math:`O(n)` steps, unlike a chain that slips back to its start), ``m`` 20 or
    30, budget :math:`5mn^2` steps, ε = 0.1: :math:`N_n`, the number of steps whose policy is
    not ε-optimal (``ExplorationTrace.non_optimal_steps``), over independent runs.

    The statement: at every length the median of :math:`N_n` is at most half the budget,
    :math:`2.5mn^2`, so that :math:`N_n` grows polynomially, at most quadratically (counting,
    R-max tries :math:`2n` pairs ``m`` times each and reaches each in :math:`O(n)` steps:
    :math:`O(mn^2)`, and Strehl, Li & Littman's PAC bound is quadratic in the states). A run
    that never settles on an ε-optimal policy has :math:`N` near the budget: that is what the
    planted bugs do, and ε-greedy Q-learning too. Refuted (``docs/statistics.md``) when the
    lower end :math:`L_n` of a distribution-free one-sided order-statistic bound of the median
    (``theory.bounds.median_lower_bound``) exceeds half the budget; each of the :math:`2|n|`
    bounds has level :math:`\alpha/(2|n|)`, the trial's level :math:`\alpha` (the claim's
    :math:`10^{-3}` split over its trials) in all, and the runs are at least what it needs.
    An earlier version also decided an exponent at most 3 from the medians at the shortest
    and longest chain; the budget itself grows as :math:`n^2`, so a learner whose counts sit
    at the budget has exponent 2 and passed it: the exponent is implied by the statement
    above, and is reported (two-point and least-squares, about 1.2 for both algorithms), not
    decided. The earlier version also failed a true statement at the standard budget: it
    required the *upper* bound of the median below half the budget, which with 16 runs at
    that level is the sample maximum, so one slow E³ run failed it. Reported, not decided,
    too: at the middle
    length, the fraction of runs that end on a non-ε-optimal policy with ``m`` = 5 and with
    ``m`` (Clopper–Pearson intervals), and for the figure the same count for the ε-greedy
    Q-learning baseline (``solvers.learning.q_learning``, its defaults ε = 0.1, α = 0.2,
    :math:`Q_0 = 0`, one episode of the same budget from state 0; its greedy policy in force,
    ``solvers.exploration.greedy_non_optimal_steps``). That fraction falls as ``m`` grows;
    :math:`N` itself grows with ``m`` once runs stop failing (every pair is tried ``m`` times),
    so "the number of non-ε-optimal steps falls as m grows" is not a statement this claim can
    make.

    Margin: the smallest over algorithms and lengths of :math:`1 - L_n/(\text{budget}_n/2)`."""
    from theory.bounds import median_lower_bound

    lengths, m, seeds = instance["lengths"], instance["m"], instance["seeds"]
    one_sided = _complexity_bound_level(instance["alpha"], len(lengths))
    parts, quantities = {}, {"m": m, "runs": len(seeds), "lengths": lengths}
    models = [river_swim(n) for n in lengths]

    def sweep(count):
        """``count(mdp, budget, rng)`` per length (rows) and seed (columns)."""
        return np.array(
            [
                [count(mdp, _complexity_budget(m, n), np.random.default_rng(s)) for s in seeds]
                for n, mdp in zip(lengths, models, strict=True)
            ],
            dtype=float,
        )

    def q_learner(mdp, steps, rng):
        trace = q_learning(mdp, episodes=1, rng=rng, start=0, max_steps=steps, record=True)
        return greedy_non_optimal_steps(
            mdp, trace.states, trace.greedy_changes, epsilon=SAMPLE_COMPLEXITY_EPSILON
        )

    quantities["q_learning_medians"] = np.median(sweep(q_learner), axis=1).tolist()
    quantities["budget_medians"] = [_complexity_budget(m, n) for n in lengths]
    for name, algorithm in (("r_max", r_max), ("e3", e3)):

        def count(mdp, steps, rng, algorithm=algorithm):
            return algorithm(
                mdp, steps=steps, rng=rng, m=m, epsilon=SAMPLE_COMPLEXITY_EPSILON, audit=False
            ).non_optimal_steps

        counts = sweep(count)
        lower = [median_lower_bound(row, one_sided) for row in counts]
        medians = np.median(counts, axis=1)
        two_point = math.log(max(medians[-1], 1.0) / max(medians[0], 1.0)) / math.log(
            lengths[-1] / lengths[0]
        )
        fitted = float(np.polyfit(np.log(lengths), np.log(np.maximum(medians, 1.0)), 1)[0])
        parts[f"{name}_within_half_budget"] = min(
            1.0 - bound / (_complexity_budget(m, n) / 2)
            for bound, n in zip(lower, lengths, strict=True)
        )
        quantities.update(
            {
                f"{name}_medians": medians.tolist(),
                f"{name}_median_lower_bounds": lower,
                f"{name}_exponent_two_point": two_point,
                f"{name}_exponent_fit": fitted,
            }
        )
    middle = lengths[len(lengths) // 2]
    for label, mm in (("small_m", instance["small_m"]), ("m", m)):
        failed = sum(
            not r_max(
                river_swim(middle),
                steps=_complexity_budget(mm, middle),
                rng=np.random.default_rng(seed),
                m=mm,
                epsilon=SAMPLE_COMPLEXITY_EPSILON,
                audit=False,
            ).optimal[-1]
            for seed in seeds
        )
        quantities[f"ends_non_optimal_{label}"] = failed / len(seeds)
        quantities[f"ends_non_optimal_{label}_interval"] = list(
            clopper_pearson(failed, len(seeds), 0.05)
        )
    margin, parts = margin_parts(**parts)
    quantities["margin_parts"] = parts
    return Outcome(
        margin=margin,
        quantities=quantities,
        tolerance=0.5,
        tolerance_note="order-statistic lower bounds of the medians (level split over the "
        "bounds) against half the budget",
    )


def river_tables(records):
    """The RiverSwim figure's LaTeX (the PDF comes from ``report --figures``)."""
    from checks.latex import figure_input

    records = [r for r in records if r.get("outcome")]
    if not records:
        return []
    q = records[0]["outcome"]["quantities"]
    caption = (
        rf"RiverSwim of length $n$: median non-$\varepsilon$-optimal steps ($\varepsilon = "
        rf"0.1$) over {q['runs']} runs of $5mn^2$ steps (dashed), R-max and E$^3$ "
        rf"($m = {q['m']}$) and $\varepsilon$-greedy Q-learning ($\varepsilon = 0.1$, "
        r"$\alpha = 0.2$, $Q_0 = 0$), first trial of the run. A count on the dashed line is a "
        r"learner that never settled on an $\varepsilon$-optimal policy within its budget."
    )
    return [("exploration-riverswim-figure", figure_input("exploration-riverswim.pdf", caption))]


def river_figures(records, directory):
    """Non-ε-optimal steps against RiverSwim's length for the three methods and the budget,
    log-log."""
    return _log_plot(
        records,
        directory,
        "exploration-riverswim.pdf",
        (
            ("r_max", "R-max"),
            ("e3", r"E$^3$"),
            ("q_learning", r"$\varepsilon$-greedy Q"),
            ("budget", "budget $5mn^2$"),
        ),
        "{}_medians",
        "RiverSwim length $n$",
        r"non-$\varepsilon$-optimal steps",
        log_x=True,
    )


def _log_plot(records, directory, filename, series, key, xlabel, ylabel, log_x=False):
    """One panel: each series' ``key.format(name)`` against the first record's lengths (the
    series named ``budget`` dashed)."""
    from checks.figures import first_quantities, line_figure

    q = first_quantities(records)
    if not q:
        return []
    lines = [
        (
            q["lengths"],
            q[key.format(name)],
            label,
            {"ls": "--", "color": "grey"} if name == "budget" else {"marker": "o"},
        )
        for name, label in series
    ]
    return line_figure(directory, filename, lines, xlabel, ylabel, log_x=log_x, log_y=True)


LOCK_LENGTHS = (5, 10, 15, 20)
LOCK_DEGREE = 3.0


def sample_lock_sweep(rng):
    """Combination locks of lengths 5..20 whose combination is the action that Q-learning's
    greedy tie-break (the first maximum) never takes, 2 or 3 actions, ε of ε-greedy in
    [0.05, 1]."""
    return {
        "lengths": list(LOCK_LENGTHS),
        "n_actions": int(rng.integers(2, 4)),
        "epsilon": float(rng.uniform(0.05, 1.0)),
        "gamma": 0.95,
    }


def epsilon_greedy_before_reward(lock, epsilon, *, accuracy=0.1):
    r"""Exact expectations for ε-greedy Q-learning from :math:`Q_0 = 0` on a combination lock
    until its first reward: every reward before it is 0, so every update leaves :math:`Q = 0`
    and the learner follows one stationary policy, the first action w.p. :math:`1 - \varepsilon
    + \varepsilon/A`, each other w.p. :math:`\varepsilon/A`. Returns the expected steps to the
    first reward (the hitting time of the open state) and the expected number of those steps
    taken in a state where that policy is not ``accuracy``-optimal.

    From state :math:`i` the policy advances w.p. :math:`p_i` (its probability of the
    combination's action) and otherwise falls back to 0, so the expected count of steps with
    weight :math:`w` before opening, :math:`h_i = w_i + p_i h_{i+1} + (1 - p_i) h_0`, is
    :math:`h_0 = \sum_k w_k \prod_{j<k} p_j / \prod_j p_j` — sums of positive terms, exact to a
    few ulps at any size (a linear solve of :math:`(I - P)h = w` loses every digit once
    :math:`h_0` nears :math:`1/u`)."""
    n, A = lock.n_states - 1, lock.n_actions
    pi = np.full((n + 1, A), epsilon / A)
    pi[:, 0] += 1 - epsilon
    opening = lock.P.toarray()[
        np.arange(n)[:, None] * A + np.arange(A), np.arange(1, n + 1)[:, None]
    ]
    advance = (pi[:n] * opening).sum(axis=1)
    reached = np.concatenate([[1.0], np.cumprod(advance)[:-1]])  # prod_{j<k} p_j
    exact = optimal_solution(lock)
    bad = (lock.evaluate(pi) < exact.V - accuracy)[:n].astype(float)
    total = float(np.prod(advance))
    return float(reached.sum() / total), float((bad * reached).sum() / total)


def lock_margin(instance):
    r"""The statement refuted: "ε-greedy Q-learning explores efficiently", made testable as
    *its steps to the first reward on a combination lock of length n grow at most like*
    :math:`n^3` (R-max's grow like :math:`n^2`: each of the :math:`nA` pairs is tried once and
    reached in at most :math:`n` steps). On locks whose combination is the action the greedy
    tie-break never takes, the learner's expected steps to the first reward :math:`H_n` are
    exact (:func:`epsilon_greedy_before_reward`: before it :math:`Q` stays 0), about
    :math:`(A/\varepsilon)^n`. The local exponent :math:`\ln(H_{20}/H_{10})/\ln 2` exceeds 3 on
    every lock drawn (no tolerance: sums of positive terms, a few ulps off, many orders below
    the decision).

    Reported beside it, on the same locks: R-max and E³ (``m`` = 1, deterministic runs) —
    their steps to the first reward, their non-ε-optimal steps and their exponents — and the
    learner's expected non-ε-optimal steps before its first reward (a lower bound on all of
    them), for the figure.

    Margin: :math:`1 - \text{exponent}/3`, negative when the growth is faster than cubic."""
    lengths, A, eps = instance["lengths"], instance["n_actions"], instance["epsilon"]
    rows = {key: [] for key in ("q_steps", "q_non_optimal", "rmax_steps", "rmax_non_optimal")}
    rows.update({"e3_steps": [], "e3_non_optimal": []})
    for n in lengths:
        lock = combination_lock(
            n, n_actions=A, combination=np.full(n, A - 1), gamma=instance["gamma"]
        )
        steps, non_optimal = epsilon_greedy_before_reward(lock, eps)
        rows["q_steps"].append(steps)
        rows["q_non_optimal"].append(non_optimal)
        for key, run in (("rmax", r_max), ("e3", e3)):
            # R-max opens the lock within n^2 A steps; E3 may also explore T steps per escape
            extra = e3_defaults(lock)[0] * (lock.n_states * A + 1) if key == "e3" else 0
            trace = run(lock, steps=4 * A * n * n + 200 + extra, rng=np.random.default_rng(0), m=1)
            rows[f"{key}_steps"].append(trace.steps_to_first_reward or math.nan)
            rows[f"{key}_non_optimal"].append(trace.non_optimal_steps)
    half, full = lengths.index(lengths[-1] // 2), len(lengths) - 1

    def exponent(values):
        return math.log(values[full] / values[half]) / math.log(lengths[full] / lengths[half])

    q_exponent = exponent(rows["q_steps"])
    return Outcome(
        margin=1.0 - q_exponent / LOCK_DEGREE,
        quantities={
            "n_actions": A,
            "epsilon": eps,
            "lengths": lengths,
            **rows,
            "q_exponent": q_exponent,
            "rmax_exponent": exponent(rows["rmax_steps"]),
            "e3_exponent": exponent(rows["e3_steps"]),
        },
        tolerance=0.0,
        tolerance_note="exact sums of positive terms; deterministic runs",
    )


def lock_tables(records):
    """The lock figure's LaTeX (the PDF comes from ``report --figures``)."""
    from checks.latex import figure_input

    records = [r for r in records if r.get("outcome")]
    if not records:
        return []
    q = records[0]["outcome"]["quantities"]
    caption = (
        rf"Combination locks with {q['n_actions']} actions: non-$\varepsilon$-optimal steps "
        rf"($\varepsilon = 0.1$) against the length $n$, R-max and E$^3$ ($m = 1$, whole runs) "
        rf"and $\varepsilon$-greedy Q-learning ($\varepsilon = {q['epsilon']:.2f}$, exact "
        r"expectation before its first reward, a lower bound), first trial of the run."
    )
    return [("exploration-lock-figure", figure_input("exploration-lock.pdf", caption))]


def lock_figures(records, directory):
    """Non-ε-optimal steps against the lock's length for the three methods, log scale."""
    return _log_plot(
        records,
        directory,
        "exploration-lock.pdf",
        (("rmax", "R-max"), ("e3", r"E$^3$"), ("q", r"$\varepsilon$-greedy Q")),
        "{}_non_optimal",
        "lock length $n$",
        r"non-$\varepsilon$-optimal steps",
    )


CLAIMS = [
    Claim(
        id="simulation-lemma-bound",
        title="The simulation lemma: a perturbed model moves a policy's value by a bounded amount",
        statement=r"\lVert V^\pi_M - V^\pi_{M'}\rVert_\infty \le \frac{\varepsilon_R + "
        r"\gamma\varepsilon_P\,\mathrm{span}(V^\pi_{M'})/2}{1-\gamma}",
        source="Kearns & Singh 2002 (simulation lemma, infinite-horizon form derived here)",
        hypotheses="two finite MDPs with the same states, actions and discount < 1; any policy",
        expect="holds",
        sample=sample_perturbation,
        evaluate=simulation_lemma_margin,
        trials=budgets(20, 200, 1000),
        strata=tuple({"family": f} for f in PERTURBATION_FAMILIES),  # each family by trial index
        margin_units="1 - error / tolerance (smallest part)",
        report_columns=[("tightness", "tightness"), ("eps_P", "epsilon_P")],
    ),
    Claim(
        id="empirical-model-concentration",
        title="The empirical distribution of n draws is L1-close to the true one",
        statement=r"P\bigl(\lVert\hat p - p\rVert_1 > \sqrt{\tfrac2n\ln\tfrac{2^k-2}{\delta}}"
        r"\bigr) \le \delta",
        source="Brafman & Tennenholtz 2002 (known pairs); L1 bound derived here",
        hypotheses="n independent draws from a distribution on k outcomes",
        expect="holds",
        sample=sample_concentration,
        evaluate=concentration_margin,
        trials=budgets(10, 50, 200),
        level=LEVEL,
        refutes="the Clopper-Pearson lower bound of the frequency of L1 deviations beyond the "
        "radius exceeds the claimed probability",
        margin_units="(delta - Clopper-Pearson lower bound) / delta",
        report_columns=[("violation rate", "violation_rate"), ("delta", "delta")],
    ),
    Claim(
        id="rmax-optimism",
        title="R-max's model is optimistic at every step of its run",
        statement=r"V^*_{\tilde M_t} \ge V^*,\ V^*_{\hat M_t} \ge V^* - "
        r"\frac{\gamma\varepsilon_P\,\mathrm{span}(V^*_{\tilde M_t})}{2(1-\gamma)}",
        source="Brafman & Tennenholtz 2002 (optimism); slack from the simulation lemma",
        hypotheses="R_max at least every reward, gamma < 1, unknown pairs routed to an absorbing "
        "state worth R_max / (1 - gamma)",
        expect="holds",
        sample=sample_rmax_run,
        evaluate=rmax_optimism_margin,
        trials=budgets(10, 60, 250),
        margin_units="1 - deficit / tolerance (worst plan, smaller part)",
        report_columns=[("plans", "plans"), ("non-optimal steps", "non_optimal_steps")],
    ),
    Claim(
        id="e3-explores-then-exploits",
        title="E3 wanders a bounded time, explores only where it can escape, and exploits "
        "near-optimally",
        statement=r"V^*(s) \le V^*_{M_K}(s) + G(p^*_T(s) + \gamma^{T+1}),\ "
        r"V^{\hat\pi}_{M_K}(s_t) \ge V^*(s_t) - \beta \text{ when exploiting}",
        source="Kearns & Singh 2002 (E3, explore-or-exploit; discounted form derived here)",
        hypotheses="gamma < 1, rewards in [0, R_max], known states after m tries of each "
        "action, the default horizon and threshold for epsilon = 0.1",
        errata="The lecture names only the exploration MDP and stops exploring when its value "
        "is 0; E3 has an exploitation MDP too and tests the probability of escaping within T "
        "steps.",
        expect="holds",
        sample=sample_e3_run,
        evaluate=e3_margin,
        trials=budgets(12, 60, 250),
        strata=tuple({"family": family} for family in E3_FAMILIES),
        margin_units="1 - loss / (bound + tolerance), exact counts (smallest part)",
        tables=e3_tables,
        report_columns=[
            ("family", "family"),
            ("wander", "wander_steps"),
            ("explore", "explore_steps"),
            ("final optimal", "final_epsilon_optimal"),
        ],
    ),
    Claim(
        id="rmax-sample-complexity-polynomial",
        title="R-max and E3 take polynomially many non-epsilon-optimal steps on RiverSwim",
        statement=r"\operatorname{med} N_n \le \text{budget}_n/2 = 2.5\,m n^2",
        source="Brafman & Tennenholtz 2002; Kearns & Singh 2002; RiverSwim from "
        "Strehl & Littman 2008",
        hypotheses="RiverSwim of length 4..20, gamma = 0.95, m = 20 or 30, epsilon = 0.1, "
        "budget 5 m n^2 steps",
        expect="holds",
        sample=sample_sample_complexity,
        evaluate=sample_complexity_margin,
        trials=budgets(1, 2, 4),
        sizes=budgets({"runs": 16}, {"runs": 16}, {"runs": 20}),
        level=LEVEL,
        refutes="the order-statistic lower bound of the median non-epsilon-optimal steps exceeds "
        "half the budget at some length, for R-max or E3",
        margin_units="1 - (lower bound of the median) / half budget, smallest over lengths",
        report_columns=[
            ("m", "m"),
            ("R-max exponent (fit)", "r_max_exponent_fit"),
            ("R-max exponent (two-point)", "r_max_exponent_two_point"),
            ("E3 exponent (fit)", "e3_exponent_fit"),
            ("E3 exponent (two-point)", "e3_exponent_two_point"),
        ],
        tables=river_tables,
        figures=river_figures,
    ),
    Claim(
        id="epsilon-greedy-explores-efficiently",
        title="Epsilon-greedy Q-learning opens a combination lock in polynomially many steps",
        statement=r"H_n = O(n^3)",
        source="Brafman & Tennenholtz 2002 (against R-max); lock constructed here",
        hypotheses="drops directed exploration: epsilon-greedy with Q0 = 0 on locks whose "
        "combination its greedy tie-break never takes",
        expect="fails",
        sample=sample_lock_sweep,
        evaluate=lock_margin,
        trials=budgets(4, 12, 40),
        margin_units="1 - local exponent of the steps to the first reward / 3",
        report_columns=[
            ("epsilon", "epsilon"),
            ("Q exponent", "q_exponent"),
            ("R-max exponent", "rmax_exponent"),
            ("E3 exponent", "e3_exponent"),
        ],
        tables=lock_tables,
        figures=lock_figures,
    ),
]
