r"""Claims on tabular temporal-difference control: Q-learning converges to :math:`Q^*` (Watkins &
Dayan 1992) and Sarsa(0) does under a GLIE exploration schedule (Singh, Jaakkola, Littman &
Szepesvári 2000), while Sarsa with a fixed exploration rate converges elsewhere.

The theorems are asymptotic (with probability 1, under Σα = ∞, Σα² < ∞ per pair, every pair
tried infinitely often; for Sarsa also greedy in the limit). A finite run cannot show a limit,
so each claim decides the observable consequence: over independent runs, the median run's
error :math:`\lVert Q_t - Q^*\rVert_\infty` falls, over 256 times the experience, by more than
the square root of the factor a convergent learner's fluctuations shrink by. A trial fails
only when the data refute that at its level: a distribution-free lower confidence bound of the
median ratio (``checks.references.convergence_toward_zero``) above the threshold, at a level
stated for the whole claim (``docs/statistics.md``). The threshold is an operational form of the
asymptotic theorem, not a finite-sample bound proven for these learners: a learner converging
to :math:`Q^*` at its stochastic-approximation rate meets it (measured below), and one that
converges to the wrong point stalls at its bias and its error ratio goes to 1: that is how the
planted bugs (a dropped discount, a missing max, an exploration rate that never decays) are
caught. The counterexample (fixed ε) is decided
exactly, from the stationary point of Sarsa's expected update. What was checked against the
sources: the bibliographic data of both papers, and that Singh et al. prove convergence of
Sarsa(0) to :math:`Q^*` under decaying (GLIE) exploration (their abstract); the theorems'
exact conditions are the standard ones and were not re-read in the papers. :math:`Q^*` comes
from certified policy iteration.
"""

from __future__ import annotations

import numpy as np

from checks.claim import Claim, Outcome, budgets
from checks.instances import random_mdp_with_every_action
from checks.references import (
    convergence_toward_zero,
    margin_parts,
    optimal_solution,
    runs_for_level,
    within,
)
from solvers.learning import q_learning, sarsa
from theory.numerics import UNIT_ROUNDOFF as U

LEVEL = 1e-3
RUNS, EPISODES, EPISODE_STEPS = 20, 1024, 64
CHECKPOINTS = (256, 16, 1)  # errors after E/256, E/16 and E episodes (the first and last decide)
STEP_EXPONENT = 0.6  # alpha = n(s, a)^-0.6: sum alpha = inf, sum alpha^2 < inf
FIXED_EPSILON = 0.5


def sample_control(rng, alpha=LEVEL, runs=RUNS, episodes=EPISODES, max_states=7):
    """A small random MDP (every action available, gamma in {0.5, 0.9}), learner seeds (at
    least as many as the trial's level needs, ``runs_for_level``) and the trial's level."""
    runs = runs_for_level(runs, alpha)
    mdp = random_mdp_with_every_action(
        rng, min_states=3, max_states=max_states, min_actions=2, gammas=(0.5, 0.9)
    )
    return {
        "mdp": mdp,
        "runs": runs,
        "episodes": episodes,
        "seeds": rng.integers(2**63, size=runs).tolist(),
        "alpha": alpha,
    }


def _step(n):
    return n**-STEP_EXPONENT


def glie_epsilon(n):
    r""":math:`\varepsilon = \min(1, 5/\sqrt{n})` at a state's :math:`n`-th decision: every
    action is tried infinitely often (:math:`\sum_n n^{-1/2} = \infty`) and the policy is greedy
    in the limit."""
    return min(1.0, 5.0 * n**-0.5)


def _runs(instance, learner, reference=None, **options):
    r"""The learner's error :math:`\lVert Q - Q_{ref}\rVert_\infty` at the checkpoints, one row
    per run, :math:`Q_{ref}` (:math:`Q^*` unless ``reference`` is given), and whether every
    episode kept to the time limit as the learner defines it (at most ``max_steps`` steps, a
    truncated episode exactly that many, and as many recorded transitions as counted steps:
    a limit off by one changes no error a statistical decision could see)."""
    mdp = instance["mdp"]
    Q_star = mdp.q_values(optimal_solution(mdp).V) if reference is None else reference
    E = instance["episodes"]
    keep = [E // c - 1 for c in CHECKPOINTS]
    errors, kept_limit = [], True
    for seed in instance["seeds"]:
        trace = learner(
            mdp,
            episodes=E,
            rng=np.random.default_rng(seed),
            alpha=_step,
            max_steps=EPISODE_STEPS,
            record=True,
            **options,
        )
        errors.append([np.abs(trace.Q_history[k] - Q_star).max() for k in keep])
        kept_limit = kept_limit and bool(
            (trace.steps <= EPISODE_STEPS).all()
            and (trace.steps[trace.truncated] == EPISODE_STEPS).all()
            and trace.states.size == trace.steps.sum()
        )
    return np.array(errors), Q_star, kept_limit


def _convergence(instance, learner, asymptotic_ratio, reference=None, **options):
    r"""Decide that the median run's error falls by more than :math:`\tau = \sqrt{\rho}`
    between the first and the last checkpoint (256 times the experience): :math:`\tau` is the
    geometric midpoint between the ratio :math:`\rho` of a learner converging to :math:`Q^*` at
    its asymptotic rate and the ratio 1 of one that stalls at a bias."""
    mdp = instance["mdp"]
    errors, Q_star, kept_limit = _runs(instance, learner, reference, **options)
    statement, decision = convergence_toward_zero(
        errors[:, 0], errors[:, -1], instance["alpha"], asymptotic_ratio
    )
    margin, parts = margin_parts(
        statement=statement, episodes_within_time_limit=1.0 if kept_limit else -1.0
    )
    scale = max(1.0, float(np.abs(Q_star).max()))
    return Outcome(
        margin=margin,
        quantities={
            "n_states": mdp.n_states,
            "n_actions": mdp.n_actions,
            "gamma": mdp.gamma,
            "median_errors": np.median(errors, axis=0).tolist(),
            "final_relative_error": float(np.median(errors[:, -1]) / scale),
            "margin_parts": parts,
            **decision,
        },
        tolerance=decision["threshold"],
        tolerance_note="order-statistic bound for the median error ratio against the square "
        "root of the asymptotic ratio",
    )


# stochastic approximation with steps n^-omega (omega < 1) fluctuates at the scale
# sqrt(alpha_n) = n^(-omega/2) around its limit (Kushner & Yin): 256 times the visits divide
# the error by 256^(omega/2)
Q_LEARNING_RATIO = 256 ** (-STEP_EXPONENT / 2)
# under the GLIE schedule a non-greedy pair is tried about sqrt(n) times in n visits of its
# state, so 256 times the experience gives it 16 times the updates
SARSA_RATIO = 16 ** (-STEP_EXPONENT / 2)


def q_learning_margin(instance):
    r"""Q-learning with uniformly random behaviour (ε = 1: every pair tried infinitely often),
    :math:`\alpha = n(s,a)^{-0.6}`, episodes of 64 steps from uniform starts (a time limit: the
    last step still bootstraps), Q0 = 0, 20 runs (30 at the thorough budget). Errors
    :math:`e = \lVert Q - Q^*\rVert_\infty` after 4 and 1024 episodes (and 64, reported); the
    median over runs of :math:`e_{1024}/e_4` gets a distribution-free lower bound :math:`\ell`
    (order statistics; level :math:`10^{-3}` for the whole claim, split over the trials).

    Statement: the median ratio is at most :math:`\tau`, the error falls *toward zero*;
    refuted when :math:`\ell > \tau`. A learner converging elsewhere
    (e.g. without the max, to the random policy's Q) also decreases, toward its bias, with a
    ratio that approaches 1. One converging to :math:`Q^*` has, once its transient has decayed
    (exponentially in :math:`\sum\alpha`), the ratio :math:`\rho` of its stochastic
    fluctuations, of size :math:`\sqrt{\alpha_n} = n^{-0.3}` in the visits :math:`n`, which grow
    in proportion to the episodes under a fixed behaviour: :math:`\rho = 256^{-0.3} = 0.19`;
    :math:`\tau = \sqrt\rho = 0.44` is the geometric midpoint between the two. Measured at the
    thorough budget's level on 30 instances: median ratios 0-0.21 (0.15-0.21 at γ = 0.5, where
    the fluctuations dominate by the first checkpoint, as :math:`\rho` predicts), upper bounds
    at most 0.35 (so the true median is below :math:`\tau` with room); without the max, the
    ratios approach 1. Margin :math:`1 - \ell/\tau`."""
    return _convergence(instance, q_learning, Q_LEARNING_RATIO, epsilon=1.0)


def sarsa_glie_margin(instance):
    r"""Sarsa(0) with the GLIE schedule :func:`glie_epsilon` (per state), otherwise as
    :func:`q_learning_margin`: on-policy, it converges to :math:`Q^*` because its policy becomes
    greedy (Singh et al. 2000's convergence result for Sarsa(0) under GLIE). The slowest pairs
    are the non-greedy ones, tried about :math:`\sum_{m\le n} 5m^{-1/2}/A \propto \sqrt n`
    times in :math:`n` visits of their state: 256 times the experience gives them 16 times the
    updates, :math:`\rho = 16^{-0.3} = 0.44` and :math:`\tau = \sqrt\rho = 0.66` (the bias of
    the ε-greedy policy decays faster, as :math:`\varepsilon \propto n^{-1/2}`). Measured at
    the thorough budget's level on 30 instances: upper bounds of the median 0.02-0.44."""
    return _convergence(instance, sarsa, SARSA_RATIO, epsilon=glie_epsilon)


def sarsa_soft_optimum_margin(instance):
    r"""Sarsa(0) with a fixed :math:`\varepsilon = 0.5` converges to :math:`Q^\varepsilon`, the
    action values of the optimal ε-greedy policy (``solvers.learning.sarsa_fixed_point``,
    certified policy iteration on the ε-soft model). Derived here: the next action is drawn
    ε-greedily from the current :math:`Q`, so Sarsa's target is an unbiased sample of
    :math:`T_\varepsilon Q = R + \gamma P[(1-\varepsilon)\max_a Q + \varepsilon\,
    \mathrm{mean}_a Q]`, a :math:`\gamma`-contraction in the sup norm (a convex combination
    of the maximum and the mean is a non-expansion); with every pair tried at a rate of at
    least :math:`\varepsilon/A` and steps :math:`n^{-0.6}`, stochastic approximation of a
    contraction converges to its fixed point :math:`Q^\varepsilon` w.p. 1. The decision is
    :func:`q_learning_margin`'s with :math:`Q^\varepsilon` for :math:`Q^*` (visits grow in
    proportion to the episodes: :math:`\rho = 256^{-0.3}`), refuted when the lower confidence
    bound of the median error ratio exceeds :math:`\tau = \sqrt\rho`.

    This is the claim that sees Sarsa's bootstrap: under GLIE, Sarsa and Q-learning share the
    limit :math:`Q^*`, so a Sarsa that bootstraps from the maximum (Q-learning's target), or
    from the action it just took instead of the next one, still passes
    ``sarsa-converges-under-glie``; with a fixed ε the two limits differ by the bias that
    ``sarsa-fixed-epsilon-converges-to-optimal`` computes, and such a learner stalls there
    (the teeth tests)."""
    from solvers.learning import sarsa_fixed_point

    soft = sarsa_fixed_point(instance["mdp"], epsilon=FIXED_EPSILON)
    return _convergence(instance, sarsa, Q_LEARNING_RATIO, soft.Q, epsilon=FIXED_EPSILON)


def sarsa_fixed_epsilon_margin(instance):
    r"""Statement under test: Sarsa(0) with a fixed ε = 0.5 (not greedy in the limit) converges
    to :math:`Q^*`. Its expected update is stationary at :math:`Q^\varepsilon`, the Q of the
    ε-soft MDP's optimum (``solvers.learning.sarsa_fixed_point``, certified policy iteration),
    where it converges instead; the statement holds only if :math:`Q^\varepsilon = Q^*`.
    Margin :math:`1 - \lVert Q^\varepsilon - Q^*\rVert_\infty/\text{tol}`, ``tol`` the two
    certified bounds (:math:`\gamma` times each value bound, plus round-off of the Q
    backup). Decided exactly; the runs (as in :func:`sarsa_glie_margin`) are reported:
    their final error sits at the bias (``median_errors`` against ``fixed_point_bias``)."""
    from solvers.learning import sarsa_fixed_point

    mdp = instance["mdp"]
    fixed = sarsa_fixed_point(mdp, epsilon=FIXED_EPSILON)
    exact = optimal_solution(mdp)
    Q_star = mdp.q_values(exact.V)
    bias = float(np.abs(fixed.Q - Q_star).max())
    scale = max(1.0, float(np.abs(Q_star).max()))
    tol = mdp.gamma * (fixed.value_error_bound + exact.value_error_bound) + 8 * U * scale
    errors, _, kept_limit = _runs(instance, sarsa, epsilon=FIXED_EPSILON)
    margin, parts = margin_parts(
        statement=within(bias, tol), episodes_within_time_limit=1.0 if kept_limit else -1.0
    )
    return Outcome(
        margin=margin,
        quantities={
            "n_states": mdp.n_states,
            "gamma": mdp.gamma,
            "fixed_point_bias": bias,
            "median_errors": np.median(errors, axis=0).tolist(),
            "margin_parts": parts,
        },
        tolerance=tol,
        tolerance_note="certified bounds of both fixed points",
    )


# what the two convergence claims share: instances, budgets, level and report
_CONVERGENCE = dict(
    sample=sample_control,
    trials=budgets(2, 6, 30),
    sizes=budgets({"runs": 20}, {"runs": 20}, {"runs": 30}),
    level=LEVEL,
    refutes="the lower confidence bound of the median error ratio exceeds its threshold tau",
    margin_units="1 - l / tau, l the lower confidence bound of the median error ratio",
    report_columns=[
        ("errors", "median_errors"),
        ("final / |Q*|", "final_relative_error"),
        ("ratio bound", "ratio_lower_bound"),
    ],
)

CLAIMS = [
    Claim(
        id="q-learning-converges",
        title="Tabular Q-learning converges to Q*",
        statement=r"\lVert Q_t - Q^*\rVert_\infty \to 0:\ "
        r"\operatorname{med}(e_{256t}/e_t) \le \sqrt{256^{-0.3}}",
        source="Watkins & Dayan 1992",
        hypotheses="finite MDP, gamma < 1, every pair tried infinitely often (random "
        "behaviour), sum alpha = inf and sum alpha^2 < inf per pair",
        expect="holds",
        evaluate=q_learning_margin,
        **_CONVERGENCE,
    ),
    Claim(
        id="sarsa-converges-under-glie",
        title="Sarsa(0) converges to Q* under a GLIE exploration schedule",
        statement=r"\varepsilon_n(s) = \min(1, 5/\sqrt{n}) \Rightarrow Q_t \to Q^*:\ "
        r"\operatorname{med}(e_{256t}/e_t) \le \sqrt{16^{-0.3}}",
        source="Singh, Jaakkola, Littman & Szepesvari 2000",
        hypotheses="finite MDP, gamma < 1, greedy in the limit with infinite exploration, sum "
        "alpha = inf and sum alpha^2 < inf per pair",
        expect="holds",
        evaluate=sarsa_glie_margin,
        **_CONVERGENCE,
    ),
    Claim(
        id="sarsa-fixed-epsilon-converges-to-soft-optimum",
        title="Sarsa(0) with a fixed exploration rate converges to the optimal epsilon-soft Q",
        statement=r"\varepsilon \equiv 0.5 \Rightarrow Q_t \to Q^\varepsilon:\ "
        r"\operatorname{med}(e_{256t}/e_t) \le \sqrt{256^{-0.3}}",
        source="Singh, Jaakkola, Littman & Szepesvari 2000",
        hypotheses="finite MDP, gamma < 1, a fixed epsilon = 0.5 (every pair tried at a "
        "positive rate), sum alpha = inf and sum alpha^2 < inf per pair",
        expect="holds",
        evaluate=sarsa_soft_optimum_margin,
        **_CONVERGENCE,
    ),
    Claim(
        id="sarsa-fixed-epsilon-converges-to-optimal",
        title="Sarsa(0) with a fixed exploration rate does not converge to Q*",
        statement=r"\varepsilon \equiv 0.5 \Rightarrow Q_t \to Q^*",
        source="Singh, Jaakkola, Littman & Szepesvari 2000",
        hypotheses="drops greedy in the limit: a fixed epsilon = 0.5",
        expect="fails",
        sample=sample_control,
        evaluate=sarsa_fixed_epsilon_margin,
        trials=budgets(2, 6, 30),
        margin_units="1 - |Q_eps - Q*| / tolerance",
        report_columns=[("|Q_eps - Q*|", "fixed_point_bias"), ("errors", "median_errors")],
    ),
]
