r"""Claims on reward shaping (Ng, Harada & Russell 1999; Wiewiora 2003).

Potential-based shaping :math:`F = \gamma\Phi(s') - \Phi(s)` shifts every policy's value by
:math:`-\Phi` and keeps the optimal policies; a non-potential ``F`` may change them; with
:math:`\Phi = V^*` the shaped problem is trivial; shaping equals a Q-value initialization for
learners whose policy depends only on differences of Q within a state; a policy that reads
absolute Q values, and a time limit, break these equivalences.

Sources: Theorem 1 of Ng, Harada & Russell (1999) and Wiewiora (2003), checked against their
abstracts; the identities used are derived in the docstrings. The grid experiment of the paper
(``ng-harada-russell-grid``) has its own module, :mod:`checks.claims.shaping_grid`.
"""

from __future__ import annotations

import numpy as np

from checks.claim import Claim, Outcome, budgets
from checks.instances import random_finite_mdp
from checks.references import margin_parts, promise_margin, within
from solvers.dp import policy_iteration
from solvers.learning import q_learning, sarsa
from theory.examples import nhr_grid
from theory.mdp import UNIT_ROUNDOFF, FiniteMDP, roundoff_bound
from theory.shaping import general_shaping, is_potential_based, potential_shaping, potential_term

U = UNIT_ROUNDOFF
TIE_TOL = 1e-9


def sample_shaping(rng, max_states=12, max_actions=3):
    mdp = random_finite_mdp(
        rng, max_states=max_states, max_actions=max_actions, gammas=(0.5, 0.9, 0.99)
    )
    scale = 10.0 ** rng.uniform(-1, 2)
    phi = rng.normal(scale=scale, size=mdp.n_states)
    pi = rng.random((mdp.n_states, mdp.n_actions))
    return {"mdp": mdp, "phi": phi, "pi": pi / pi.sum(axis=1, keepdims=True)}


def _advantages(mdp, V):
    Q = mdp.q_values(V)
    return Q - Q.max(axis=1, keepdims=True)


def optimal_policies_margin(instance):
    r"""Optimal action sets of :math:`M` and :math:`M'` coincide.

    By the corollary :math:`Q^*_{M'} = Q^*_M - \Phi(s)`, the advantages
    :math:`Q^*(s,a) - \max_b Q^*(s,b)` of the two problems are equal. Measured: their largest
    difference ``d``, with each :math:`Q^*` computed from a certified :math:`V^*` (bound
    :math:`b`), so each advantage is off by at most :math:`2\gamma b` plus round-off. Margin
    :math:`1 - d/\text{tol}`; the optimal action sets (advantage within :math:`10^{-9}` of 0)
    are compared too, and a difference between them beyond the tolerance is a failure. Both
    references are held to their promised accuracy (:mod:`checks.references`).
    """
    mdp, phi = instance["mdp"], instance["phi"]
    shaped = potential_shaping(mdp, phi)
    a, b = policy_iteration(mdp), policy_iteration(shaped)
    adv, adv_s = _advantages(mdp, a.V), _advantages(shaped, b.V)
    d = float(np.abs(adv - adv_s).max())
    scale = (
        mdp.reward_bound
        + np.abs(phi).max()
        + (1 + mdp.gamma) * max(np.abs(a.V).max(), np.abs(b.V).max())
    )
    tol = 2 * mdp.gamma * (a.value_error_bound + b.value_error_bound) + 4 * roundoff_bound(
        mdp.max_successors, scale
    )
    tie = max(TIE_TOL, tol)
    same_sets = bool(np.array_equal(adv >= -tie, adv_s >= -tie))
    margin, parts = margin_parts(
        advantages=within(d, tol),
        optimal_sets=1.0 if same_sets else -1.0,
        reference_promise=promise_margin(a.value_error_bound, mdp),
        shaped_reference_promise=promise_margin(b.value_error_bound, shaped),
    )
    return Outcome(
        margin=margin,
        quantities={
            "n_states": mdp.n_states,
            "gamma": mdp.gamma,
            "advantage_gap": d,
            "same_optimal_sets": same_sets,
            "margin_parts": parts,
        },
        tolerance=tol,
        tolerance_note="certified V* errors times 2 gamma, plus round-off",
    )


def value_shift_margin(instance):
    r""":math:`V^\pi_{M'} = V^\pi_M - \Phi` for a random stochastic :math:`\pi`.

    Both values come from certified linear solves (bounds :math:`e, e'`, each held to its
    promised accuracy, :mod:`checks.references`); margin
    :math:`1 - \max|V^\pi_{M'} + \Phi - V^\pi_M| / (e + e' + \text{round-off})`.

    Part ``recognized_as_potential_based``: :func:`theory.shaping.is_potential_based` must say
    yes to the potential-based :math:`F = \gamma\Phi(s') - \Phi(s)` of this trial (+1, else -1):
    the counterexample claims rely on it to say no only to shapings that are not (a test that
    said no to every shaping passed them unnoticed).
    """
    mdp, phi, pi = instance["mdp"], instance["phi"], instance["pi"]
    shaped = potential_shaping(mdp, phi)
    ev, ev_s = mdp.evaluate(pi, full_output=True), shaped.evaluate(pi, full_output=True)
    err = float(np.abs(ev_s.V + phi - ev.V).max())
    tol = ev.error_bound + ev_s.error_bound + 4 * U * (np.abs(phi).max() + np.abs(ev.V).max())
    recognized, _, _ = is_potential_based(mdp, potential_term(phi, mdp.gamma))
    margin, parts = margin_parts(
        value_shift=within(err, tol),
        recognized_as_potential_based=1.0 if recognized else -1.0,
        evaluation_promise=promise_margin(ev.error_bound, mdp),
        shaped_evaluation_promise=promise_margin(ev_s.error_bound, shaped),
    )
    return Outcome(
        margin=margin,
        quantities={
            "gamma": mdp.gamma,
            "n_states": mdp.n_states,
            "error": err,
            "margin_parts": parts,
        },
        tolerance=tol,
        tolerance_note="certified evaluation errors plus round-off of the sum",
    )


def sample_corridor(rng, max_cells=12):
    """A corridor ``0..n-1`` with the goal at ``n-1``: actions left/right (deterministic,
    walls keep the agent in place), reward 0 per step and ``G`` on entering the goal, with
    ``G`` at most half the value ``1/(1 - gamma^2)`` of the shaped back-and-forth loop."""
    n = int(rng.integers(4, max_cells + 1))
    gamma = float(rng.choice([0.95, 0.99, 0.999]))
    return {"n": n, "goal_reward": float(rng.uniform(1, 0.5 / (1 - gamma**2))), "gamma": gamma}


def _corridor(n, goal_reward, gamma):
    S, A = n, 2
    P = np.zeros((S * A, S))
    R = np.zeros((S, A))
    for s in range(S):
        for a, step in enumerate((-1, 1)):
            nxt = s if s == n - 1 else min(max(s + step, 0), n - 1)
            P[s * A + a, nxt] = 1.0
            if nxt == n - 1 and s != n - 1:
                R[s, a] = goal_reward
    return FiniteMDP(P, R, gamma)


def non_potential_margin(instance):
    r"""The "reward for moving closer" shaping (+1 whenever the distance to the goal drops) is
    not potential-based (its least-squares potential leaves a residual; the two-cell cycle has
    discounted sum :math:`1 \ne (\gamma^2 - 1)\Phi(s)` at :math:`\gamma \to 1`), and it changes
    the optimal policy: looping earns :math:`1/(1-\gamma^2)`, more than the goal's reward.
    Statement tested: "the optimal action sets of :math:`M` and :math:`M + F` coincide" (the
    same policies are optimal); margin +1 if they do, minus the fraction of states where they
    differ otherwise. A counterexample must drop the hypothesis it is about: a trial whose
    shaping :func:`theory.shaping.is_potential_based` finds potential-based is no
    counterexample, margin +1 (a test of potential-basedness that said yes to this shaping
    once passed unnoticed, the verdict only reported)."""
    mdp = _corridor(instance["n"], instance["goal_reward"], instance["gamma"])
    goal = instance["n"] - 1

    def F(s, a, s2):
        return ((goal - s2) < (goal - s)).astype(float)

    shaped = general_shaping(mdp, F)
    potential, _, residual = is_potential_based(mdp, F)
    a, b = policy_iteration(mdp), policy_iteration(shaped)
    adv, adv_s = _advantages(mdp, a.V), _advantages(shaped, b.V)
    sets, sets_s = adv >= -TIE_TOL, adv_s >= -TIE_TOL
    differ = (sets != sets_s).any(axis=1)
    differ[goal] = False
    frac = float(differ.mean())
    return Outcome(
        margin=1.0 if frac == 0 or potential else -frac,
        quantities={
            "n": instance["n"],
            "gamma": mdp.gamma,
            "goal_reward": instance["goal_reward"],
            "states_with_different_policy": int(differ.sum()),
            "potential_based": bool(potential),
            "potential_residual": residual,
        },
        tolerance=TIE_TOL,
        tolerance_note="tie tolerance of the optimal action sets",
    )


def optimal_value_potential_margin(instance):
    r"""With :math:`\Phi = V^*`, one value-iteration sweep of :math:`M'` from 0 returns 0:
    :math:`T'(0) = \max_a(R + \gamma PV^* - V^*) = TV^* - V^* = 0`. With the certified
    :math:`\hat V^*` (bound :math:`b`), :math:`|T\hat V - \hat V| \le (1+\gamma)b` plus
    round-off; margin :math:`1 - \lVert T'(0)\rVert_\infty/\text{tol}`, with :math:`b` held to
    its promised accuracy (:mod:`checks.references`)."""
    mdp = instance["mdp"]
    exact = policy_iteration(mdp)
    shaped = potential_shaping(mdp, exact.V)
    sweep = shaped.bellman(np.zeros(mdp.n_states))
    lhs = float(np.abs(sweep).max())
    tol = (1 + mdp.gamma) * exact.value_error_bound + 4 * roundoff_bound(
        mdp.max_successors, mdp.reward_bound + 2 * np.abs(exact.V).max()
    )
    margin, parts = margin_parts(
        sweep=within(lhs, tol), reference_promise=promise_margin(exact.value_error_bound, mdp)
    )
    return Outcome(
        margin=margin,
        quantities={
            "gamma": mdp.gamma,
            "n_states": mdp.n_states,
            "sweep_norm": lhs,
            "margin_parts": parts,
        },
        tolerance=tol,
        tolerance_note="(1 + gamma) x certified error of V*, plus round-off",
    )


def sample_learning(rng, episodes=150):
    side = int(rng.integers(3, 7))
    mdp, start, goal, phi0 = nhr_grid(side)
    phi = phi0 * rng.uniform(0.2, 2.0)
    phi[goal] = 0.0  # Wiewiora's equivalence needs the terminal potential 0
    return {
        "mdp": mdp,
        "start": start,
        "goal": goal,
        "phi": phi,
        "episodes": episodes,
        "learner": ["q", "sarsa"][int(rng.integers(2))],
        "Q0": rng.normal(size=(mdp.n_states, mdp.n_actions)),
        "seed": int(rng.integers(2**31)),
        # gamma < 1 too: at gamma = 1 a shaping term without its discount is invisible
        "gamma": float(rng.choice([1.0, 0.99, 0.9])),
    }


def _pair_of_runs(instance, policy=None):
    learner = q_learning if instance["learner"] == "q" else sarsa
    common = dict(
        episodes=instance["episodes"],
        start=instance["start"],
        terminal=[instance["goal"]],
        gamma=instance["gamma"],
        alpha=0.2,
        epsilon=0.1,
        record=True,
        max_steps=5000,
        policy=policy,
    )
    phi, Q0 = instance["phi"], instance["Q0"]
    shaped = learner(
        instance["mdp"], rng=np.random.default_rng(instance["seed"]), potential=phi, Q0=Q0, **common
    )
    initialized = learner(
        instance["mdp"], rng=np.random.default_rng(instance["seed"]), Q0=Q0 + phi[:, None], **common
    )
    return shaped, initialized


def q_initialization_margin(instance):
    r"""Wiewiora (2003): a learner with shaping :math:`\gamma\Phi(s') - \Phi(s)` and
    :math:`Q_0`, and the same learner without shaping started at :math:`Q_0 + \Phi`, fed the
    same random stream, take the same actions and keep :math:`Q' = Q + \Phi` at every step
    (checked after every episode).

    Tolerance: each update of the two learners rounds differently by at most
    :math:`4u\,m` with :math:`m` the largest magnitude involved (Q values, potential, reward),
    and the differences add up at worst linearly: :math:`\text{tol} = 4u\,m\,n` after ``n``
    updates. Margin :math:`1 - \max|Q' - Q - \Phi|/\text{tol}`, and -1 if an action differs.
    """
    shaped, initialized = _pair_of_runs(instance)
    phi = instance["phi"]
    same_actions = bool(np.array_equal(shaped.actions, initialized.actions))
    n = len(shaped.actions)
    err = (
        float(np.abs(initialized.Q_history - shaped.Q_history - phi[None, :, None]).max())
        if same_actions
        else np.inf
    )
    m = max(
        np.abs(initialized.Q_history).max(), np.abs(shaped.Q_history).max(), np.abs(phi).max(), 1.0
    )
    tol = 4 * U * m * max(n, 1)
    return Outcome(
        margin=(1 - err / tol) if same_actions else -1.0,
        quantities={
            "learner": instance["learner"],
            "gamma": instance["gamma"],
            "steps": n,
            "max_gap": err,
            "same_actions": same_actions,
        },
        tolerance=tol,
        tolerance_note="linear accumulation of per-update round-off",
    )


def absolute_policy_margin(instance):
    r"""A policy that reads absolute Q values ("explore while :math:`\max_a Q(s,a)` is below a
    threshold") breaks the equivalence: the shaped and the initialized learners then take
    different actions. Statement tested: "they take the same actions"; margin +1 if they do,
    -1 if not. The threshold is the median of :math:`\Phi`, so that one learner explores where
    the other exploits."""
    threshold = float(np.median(instance["phi"]))

    def absolute(q, u_explore, u_action):
        if q.max() < threshold or u_explore < 0.1:
            return int(u_action * q.size)
        return int(np.argmax(q))

    shaped, initialized = _pair_of_runs(instance, policy=absolute)
    n = min(len(shaped.actions), len(initialized.actions))
    same = bool(
        len(shaped.actions) == len(initialized.actions)
        and np.array_equal(shaped.actions, initialized.actions)
    )
    first = int(np.argmax(shaped.actions[:n] != initialized.actions[:n])) if not same else -1
    return Outcome(
        margin=1.0 if same else -1.0,
        quantities={
            "learner": instance["learner"],
            "first_difference": first,
            "threshold": threshold,
        },
        tolerance=0.0,
        tolerance_note="an equality of action sequences",
    )


def sample_time_limit(rng, max_states=8):
    """A random MDP and a potential built to flip one last-stage decision: at a state ``s*``
    with two actions ``a1`` (best one-step reward) and ``a2`` whose transition rows differ,
    ``phi = K (P(.|s*, a2) - P(.|s*, a1))`` with ``K`` large enough that
    ``gamma (P phi)(s*, a2) - gamma (P phi)(s*, a1) = gamma K |P_a2 - P_a1|^2`` exceeds
    ``R(s*, a1) - R(s*, a2)`` twice over; plus small random noise."""
    while True:
        mdp = random_finite_mdp(
            rng,
            min_states=3,
            max_states=max_states,
            min_actions=2,
            max_actions=3,
            gammas=(0.9, 0.99),
        )
        S, A = mdp.n_states, mdp.n_actions
        s_star = int(rng.integers(S))
        a1 = int(np.argmax(mdp.R[s_star]))
        a2 = int(np.argmin(mdp.R[s_star]))
        rows = mdp.P[[s_star * A + a2, s_star * A + a1]].toarray()
        diff = rows[0] - rows[1]
        if a1 != a2 and (diff**2).sum() > 1e-6:
            break
    gap = mdp.R[s_star, a1] - mdp.R[s_star, a2]
    K = 2 * (gap + 1.0) / (mdp.gamma * (diff**2).sum())
    phi = K * diff + rng.normal(scale=0.01, size=S)
    return {"mdp": mdp, "H": int(rng.integers(2, 6)), "phi": phi, "s_star": s_star}


def time_limit_margin(instance):
    r"""With a time limit ``H`` (episodes truncated, no terminal correction), the shaped return
    of a trajectory is the original one plus :math:`\gamma^H\Phi(s_H) - \Phi(s_0)`, which depends
    on the final state: the optimal (time-dependent) policies of :math:`M` and :math:`M'` differ.
    Both are computed exactly by backward induction. Statement tested: "the optimal action sets
    coincide at every stage and state" (policy invariance: the same policies are optimal);
    margin +1 if so, otherwise minus the fraction of (stage, state) pairs where they differ.
    The generator makes the best one-step action ``a1`` of ``s*`` strictly worse than ``a2``
    under the shaped last-stage reward, so ``a1`` is optimal in one problem only."""
    mdp, H, phi = instance["mdp"], instance["H"], instance["phi"]
    shaped = potential_shaping(mdp, phi)
    differ, total = 0, 0
    V, Vs = np.zeros(mdp.n_states), np.zeros(mdp.n_states)
    for _ in range(H):
        Q, Qs = mdp.q_values(V), shaped.q_values(Vs)
        opt = Q >= Q.max(axis=1, keepdims=True) - TIE_TOL
        opt_s = Qs >= Qs.max(axis=1, keepdims=True) - TIE_TOL
        differ += int((opt != opt_s).any(axis=1).sum())
        total += mdp.n_states
        V, Vs = Q.max(axis=1), Qs.max(axis=1)
    frac = differ / total
    return Outcome(
        margin=1.0 if differ == 0 else -frac,
        quantities={"H": H, "gamma": mdp.gamma, "stage_states_differing": differ, "total": total},
        tolerance=TIE_TOL,
        tolerance_note="tie tolerance of the optimal action sets",
    )


# The grid experiment of Ng, Harada & Russell (1999, section 4), as the lecture states it.


_T = budgets(20, 200, 2000)
_S = budgets({"max_states": 12}, {"max_states": 40}, {"max_states": 100, "max_actions": 5})
NHR = "Ng, Harada & Russell 1999, ICML, Theorem 1"

CLAIMS = [
    Claim(
        id="shaping-preserves-optimal-policies",
        title="Potential-based shaping keeps the optimal policies",
        statement=r"F = \gamma\Phi(s') - \Phi(s) \Rightarrow \arg\max_a Q^*_{M'}(s,\cdot) = "
        r"\arg\max_a Q^*_M(s,\cdot)",
        source=NHR + " (sufficiency)",
        hypotheses="finite MDP, 0 <= gamma < 1, any bounded potential",
        expect="holds",
        sample=sample_shaping,
        evaluate=optimal_policies_margin,
        trials=_T,
        sizes=_S,
        margin_units="1 - advantage gap / certified tolerance",
    ),
    Claim(
        id="shaping-shifts-every-policy-value",
        title="Potential-based shaping shifts every policy's value by -Phi",
        statement=r"V^\pi_{M'} = V^\pi_M - \Phi \text{ for every } \pi",
        source=NHR + ", corollary; CS 287 Lecture 20",
        hypotheses="finite MDP, 0 <= gamma < 1, stochastic policies included",
        expect="holds",
        sample=sample_shaping,
        evaluate=value_shift_margin,
        trials=_T,
        sizes=_S,
        margin_units="1 - |V'^pi + Phi - V^pi| / certified tolerance",
    ),
    Claim(
        id="non-potential-shaping-preserves-optimal-policies",
        title="A non-potential shaping term can change the optimal policy",
        statement=r"F \ne \gamma\Phi(s') - \Phi(s) \not\Rightarrow "
        r"\arg\max Q^*_{M+F} = \arg\max Q^*_M",
        source=NHR + " (necessity)",
        hypotheses="drops potential-basedness: +1 for every move closer to the goal",
        expect="fails",
        sample=sample_corridor,
        evaluate=non_potential_margin,
        trials=budgets(10, 100, 1000),
        sizes=budgets({"max_cells": 12}, {"max_cells": 30}, {"max_cells": 60}),
        margin_units="+1 same optimal sets, else minus the fraction of states that differ",
    ),
    Claim(
        id="shaping-with-optimal-value-potential",
        title="With Phi = V*, the shaped problem is solved by V = 0",
        statement=r"\Phi = V^* \Rightarrow V^*_{M'} \equiv 0,\ T'(0) = 0",
        source='CS 287 Lecture 20 ("a good potential"); ' + NHR,
        hypotheses="finite MDP, 0 <= gamma < 1",
        expect="holds",
        sample=sample_shaping,
        evaluate=optimal_value_potential_margin,
        trials=_T,
        sizes=_S,
        errata="The slide's second line writes R + gamma V*(s') - V(s) + gamma V(s'); it should "
        "read -V*(s), since F = gamma V*(s') - V*(s).",
        margin_units="1 - ||T'(0)||_inf / tolerance",
    ),
    Claim(
        id="shaping-equals-q-initialization",
        title="Shaping equals Q-value initialization (Wiewiora 2003)",
        statement=r"Q'_t(s,a) = Q_t(s,a) + \Phi(s) \text{ and identical actions, for all } t",
        source="Wiewiora 2003, JAIR 19:205-208",
        hypotheses="same experience (random stream), a policy that depends on Q differences "
        "within a state (epsilon-greedy), Phi(terminal) = 0",
        expect="holds",
        sample=sample_learning,
        evaluate=q_initialization_margin,
        trials=budgets(6, 40, 200),
        sizes=budgets({"episodes": 100}, {"episodes": 500}, {"episodes": 2000}),
        margin_units="1 - max|Q' - Q - Phi| / round-off bound; -1 if an action differs",
    ),
    Claim(
        id="shaping-equals-q-initialization-absolute-policy",
        title="A policy reading absolute Q values breaks the shaping-initialization equivalence",
        statement=r"\pi \text{ depends on } \max_a Q(s,a) \not\Rightarrow "
        r"\text{identical actions}",
        source="Wiewiora 2003 (advantage-based policies)",
        hypotheses="drops advantage-based policies: explore while max Q is below a threshold",
        expect="fails",
        sample=sample_learning,
        evaluate=absolute_policy_margin,
        trials=budgets(6, 40, 200),
        sizes=budgets({"episodes": 30}, {"episodes": 100}, {"episodes": 300}),
        margin_units="+1 identical action sequences, -1 otherwise",
    ),
    Claim(
        id="shaping-preserves-optimal-policies-time-limit",
        title="With a time limit, potential-based shaping can change the optimal policy",
        statement=r"\text{horizon } H:\ \arg\max Q^{*,H}_{M'} \ne \arg\max Q^{*,H}_M "
        r"\text{ for some stage and state}",
        source="Grzes 2017 (time limits break the invariance)",
        hypotheses="drops the infinite horizon: episodes truncated at H with no terminal "
        "potential correction",
        expect="fails",
        sample=sample_time_limit,
        evaluate=time_limit_margin,
        trials=budgets(10, 100, 1000),
        sizes=budgets({"max_states": 8}, {"max_states": 20}, {"max_states": 50}),
        margin_units="+1 same optimal sets, else minus the fraction of (stage, state) differing",
    ),
]
