r"""The grid experiment of Ng, Harada & Russell (1999), section 4: Sarsa(0) on the 10x10 grid
world, without shaping and with the potentials :math:`0.5\Phi_0` and :math:`\Phi_0`, and the
non-potential "bicycle" term that breaks it. A learning experiment decided with confidence
intervals over runs; its invariance part is stated up to the resolution of a constant-step
learner (see :func:`grid_margin`). Part of the ``shaping`` family; its learning-curve figure and
table are the ``ng-harada-russell-grid`` claim's own report hooks.
"""

from __future__ import annotations

import numpy as np

from checks.claim import Claim, Outcome, budgets
from checks.claims.shaping import TIE_TOL
from checks.latex import figure_input
from checks.references import runs_for_level
from solvers.dp import policy_iteration
from solvers.learning import sarsa, sarsa_fixed_point
from theory.bounds import median_confidence_interval, median_lower_bound, median_upper_bound
from theory.examples import nhr_grid
from theory.mdp import UNIT_ROUNDOFF

U = UNIT_ROUNDOFF

GRID_ALPHA, GRID_EPSILON = 0.2, 0.1
GRID_CONDITIONS = (("none", 0.0), ("half_phi0", 0.5), ("phi0", 1.0))  # name, scale of Phi_0
GRID_LEVEL = 1e-3
GRID_AGREEMENT = 0.95
GRID_SPEEDUP = 2
GRID_BOUNDS = 7  # one-sided bounds per trial: four of early steps, three of agreement
RESOLUTION_Z = 2.0
EARLY_EPISODES, LATE_EPISODES = 10, 100
BICYCLE_BONUS, BICYCLE_TIME_LIMIT = 3.0, 60


def sample_grid_experiment(rng, seeds=20, episodes=2000, side=10, conditions=3, alpha=GRID_LEVEL):
    """One repetition of the experiment: a learner seed per run and shaping condition (three:
    ``GRID_CONDITIONS``; one for the non-potential variant; at least as many runs as the
    trial's level needs), and the trial's level."""
    seeds = runs_for_level(seeds, alpha / GRID_BOUNDS)
    return {
        "side": side,
        "episodes": episodes,
        "seeds": rng.integers(2**63, size=(conditions, seeds), dtype=np.int64).tolist(),
        "alpha": alpha,
    }


def _curve_episodes(episodes):
    """Episodes (0-based) at which the learning curves are stored: every one of the first 100,
    then 60 log-spaced ones."""
    head = np.arange(min(episodes, 100))
    tail = np.geomspace(100, episodes, 60).astype(np.int64) - 1 if episodes > 100 else []
    return np.unique(np.concatenate([head, tail])).astype(np.int64)


class _GridReference:
    """Exact solutions of the grid, and the learners' resolution (see ``grid_margin``)."""

    def __init__(self, side):
        self.mdp, self.start, self.goal, self.phi0 = nhr_grid(side)
        mdp = self.mdp
        S = mdp.n_states
        solution = policy_iteration(mdp)
        Q = mdp.q_values(solution.V_policy)
        self.V_star = solution.V_policy
        self.advantage = Q - Q.max(axis=1, keepdims=True)
        self.advantage_error = 2 * mdp.gamma * solution.value_error_bound
        self.best = Q.argmax(axis=1)
        self.fixed_point = sarsa_fixed_point(mdp, epsilon=GRID_EPSILON)
        self.sd = np.sqrt(GRID_ALPHA / (2 - GRID_ALPHA) * self.fixed_point.target_variance)
        self.counted = np.arange(S) != self.goal

    def agreement(self, greedy):
        """Fractions of non-goal states whose greedy action is optimal up to the learners'
        resolution, and exactly (ties within the certified error)."""
        S = self.mdp.n_states
        rows = np.arange(S)
        tau = RESOLUTION_Z * np.hypot(self.sd[rows, self.best], self.sd[rows, greedy])
        adv = self.advantage[rows, greedy]
        resolved = adv >= -(tau + self.advantage_error)
        exact = adv >= -max(TIE_TOL, self.advantage_error)
        return float(resolved[self.counted].mean()), float(exact[self.counted].mean())

    def runs(self, seeds, episodes, **shaping):
        steps, resolved, exact = [], [], []
        for seed in seeds:
            trace = sarsa(
                self.mdp,
                episodes=episodes,
                rng=np.random.default_rng(seed),
                alpha=GRID_ALPHA,
                epsilon=GRID_EPSILON,
                start=self.start,
                terminal=[self.goal],
                gamma=1.0,
                **shaping,
            )
            # the shaped Q plus Phi(s) is the Q of an unshaped learner started at Q0 + Phi
            # (Wiewiora), and adding Phi(s) leaves every state's argmax unchanged
            r, x = self.agreement(trace.Q.argmax(axis=1))
            steps.append(trace.steps)
            resolved.append(r)
            exact.append(x)
        return np.array(steps), np.array(resolved), np.array(exact)


def grid_margin(instance):
    r"""Ng, Harada & Russell's 10x10 grid with Sarsa(0), ε = 0.1, α = 0.2, undiscounted, Q
    initialized to 0, no shaping and :math:`\Phi = 0.5\Phi_0, \Phi_0` (``theory.examples.
    nhr_grid``; start and goal in opposite corners. The paper's text could not be found, so its
    corners, run and trial counts could not be checked; this claim fixes 2000 episodes and 20 runs
    per condition).

    Two statements about medians over the runs, each refuted (``docs/statistics.md``) only when
    distribution-free one-sided confidence bounds (order statistics, ``theory.bounds.
    median_lower_bound`` and ``median_upper_bound``) show it false. Level: the claim has level
    :math:`10^{-3}` as a whole; a trial decides at :math:`10^{-3}/n_{trials}` and splits it over
    its seven one-sided bounds (Bonferroni), at :math:`\alpha/7` each; the runs are at least
    what that level needs:

    (a) early learning: with :math:`E_c` the median over runs of the mean steps of the first 10
    episodes under condition :math:`c`, :math:`E_{0.5\Phi_0} \le E_{none}/2` and
    :math:`E_{\Phi_0} \le E_{0.5\Phi_0}`; refuted when the lower bound of the left side
    exceeds the upper bound of the right. The paper shows the order none, 0.5Φ₀, Φ₀; the
    factor 2 is this claim's quantitative reading of the first step (measured 4.9; 1.6 for the
    second, too close to 1 for a factor), chosen so that learners that ignore the potential
    (equal medians) are refuted, which the plain order cannot do;

    (b) invariance: after the last episode, every condition's greedy policy agrees with VI's
    optimal policy on at least 95% of the 99 non-goal states (the median agreement; refuted
    when its upper confidence bound is below 0.95), *up to the learners' resolution*.

    Resolution. Constant-step Sarsa does not converge: :math:`Q(s,a)` is an exponentially
    weighted average of its TD targets with weights :math:`\alpha(1-\alpha)^k`, whose stationary
    variance is :math:`v(s,a) = \alpha\sigma^2(s,a)/(2-\alpha)` for independent targets of
    variance :math:`\sigma^2(s,a)`, computed exactly at the ε-greedy fixed point
    (``solvers.learning.sarsa_fixed_point``). Two action values at one state are estimated from
    different samples, so the greedy action ``b`` counts as optimal when its advantage
    :math:`A^*(s,b) \ge -\tau(s,b) - 2\gamma b_V` with :math:`\tau = z\sqrt{v(s,a^*) + v(s,b)}`,
    :math:`z = 2` (a gap below two standard deviations is not resolved) and :math:`b_V` the
    certified error of :math:`V^*`. The model ignores the noise that the bootstrap propagates;
    measured over 4000 late episodes of one run, the true standard deviation of
    :math:`Q(s,a^*) - Q(s,b)` (b second-best) is 1.0-2.9 times the modelled one (10th
    percentile to maximum, median 1.9), so the criterion is stricter than a true two-sigma
    rule. Nor is it loose: on every state the third-best and worse actions (advantages -0.85
    to -2.1 steps) lie beyond :math:`\tau` (0.46-1.10 steps), so only the best two can pass.

    Why not exact action sets: a quarter of the grid's states have best and second-best actions
    within :math:`6.4\cdot10^{-3}` steps (a tenth within :math:`3\cdot10^{-5}`), far below the
    learners' noise (0.15-0.42 steps per action value modelled, about twice that measured);
    agreement with the exact sets is 54-70% for every condition and every run length tried
    (reported as ``exact_agreement``). That is a finding about the statement "ends at VI's
    optimal policy on 95% of states", not about shaping; the exact fixed point's greedy policy
    meets the resolution criterion on every state.

    Margin: the smallest of (a) :math:`1 - 2\ell_{0.5\Phi_0}/u_{none}` and :math:`1 -
    \ell_{\Phi_0}/u_{0.5\Phi_0}`, (b) :math:`(\text{upper bound} - 0.95)/0.05`.
    """
    ref = _GridReference(instance["side"])
    E = instance["episodes"]
    keep = _curve_episodes(E)
    q = {
        "episodes": E,
        "runs": len(instance["seeds"][0]),
        "z": RESOLUTION_Z,
        "alpha": instance["alpha"],
    }
    level = instance["alpha"] / GRID_BOUNDS
    intervals, uppers, curves = [], [], {}
    for (key, scale), seeds in zip(GRID_CONDITIONS, instance["seeds"], strict=True):
        phi = scale * ref.phi0
        phi[ref.goal] = 0.0
        steps, resolved, exact = ref.runs(seeds, E, potential=phi if scale else None)
        early = steps[:, :EARLY_EPISODES].mean(axis=1)
        lo, hi = median_lower_bound(early, level), median_upper_bound(early, level)
        a_hi = median_upper_bound(resolved, level)
        intervals.append((lo, hi))
        uppers.append(a_hi)
        q[f"early_median_{key}"] = float(np.median(early))
        q[f"early_interval_{key}"] = [lo, hi]
        q[f"late_steps_{key}"] = float(np.median(steps[:, -LATE_EPISODES:].mean(axis=1)))
        q[f"agreement_{key}"] = float(np.median(resolved))
        q[f"agreement_upper_{key}"] = a_hi
        q[f"exact_agreement_{key}"] = float(np.median(exact))
        curves[key] = np.percentile(steps[:, keep], [25, 50, 75], axis=0).round(1).tolist()
    (_, hi0), (lo1, hi1), (lo2, _) = intervals
    separation = min(1 - GRID_SPEEDUP * lo1 / hi0, 1 - lo2 / hi1)
    agreement = (min(uppers) - GRID_AGREEMENT) / (1 - GRID_AGREEMENT)
    q.update(
        separation=separation,
        optimal_steps=float(-ref.V_star[ref.start]),
        optimal_epsilon_greedy_steps=float(-ref.fixed_point.V[ref.start]),
        fixed_point_agreement=ref.agreement(ref.fixed_point.Q.argmax(axis=1))[0],
        curve_episodes=(keep + 1).tolist(),
        curves=curves,
    )
    return Outcome(
        margin=min(separation, agreement),
        quantities=q,
        tolerance=RESOLUTION_Z,
        tolerance_note="order-statistic bounds, seven per trial at the trial's level; "
        "two-sigma resolution of constant-step Sarsa",
    )


def _closer_bonus(side, goal):
    r, c = np.divmod(np.arange(side * side), side)
    distance = (side - 1 - r) + (side - 1 - c)

    def F(s, a, s_next):
        return BICYCLE_BONUS * ((distance[s_next] < distance[s]) & (s != goal))

    return F


def grid_non_potential_margin(instance):
    r"""The invariance part (b) of ``ng-harada-russell-grid`` with a non-potential shaping
    term: +3 for every move that decreases the Manhattan distance to the goal (Randløv &
    Alstrøm's "bicycle"). A step away and back earns :math:`3 - 2 = +1`, so the
    shaped learner learns to circle; with :math:`\gamma = 1` its episodes then never end, and a
    time limit of 60 steps is imposed. The time limit is not what breaks (b): under the optimal
    ε-greedy policy of the unshaped grid an episode outlasts 60 steps with probability
    ``p_unshaped_truncated`` (reported; 4.9e-5).

    Same runs, seeds, resolution and decision as ``ng-harada-russell-grid`` (b), except that a
    violation must be confident: margin :math:`(\text{upper bound} - 0.95)/0.05`, negative when
    the upper confidence bound of the median agreement is below 0.95.
    """
    ref = _GridReference(instance["side"])
    E = instance["episodes"]
    steps, resolved, exact = ref.runs(
        instance["seeds"][0],
        E,
        shaping=_closer_bonus(instance["side"], ref.goal),
        max_steps=BICYCLE_TIME_LIMIT,
    )
    _, upper = median_confidence_interval(resolved, GRID_LEVEL)
    pi = ref.fixed_point.policy
    P = ref.mdp.policy_matrix(pi)[ref.counted][:, ref.counted]
    alive = np.zeros(P.shape[0])
    alive[np.searchsorted(np.flatnonzero(ref.counted), ref.start)] = 1.0
    for _ in range(BICYCLE_TIME_LIMIT):
        alive = P.T @ alive
    return Outcome(
        margin=(upper - GRID_AGREEMENT) / (1 - GRID_AGREEMENT),
        quantities={
            "episodes": E,
            "runs": len(instance["seeds"][0]),
            "agreement": float(np.median(resolved)),
            "agreement_upper": upper,
            "exact_agreement": float(np.median(exact)),
            "late_truncated": float(np.mean(steps[:, -LATE_EPISODES:] >= BICYCLE_TIME_LIMIT)),
            "p_unshaped_truncated": float(alive.sum()),
        },
        tolerance=RESOLUTION_Z,
        tolerance_note="order-statistic interval at level 1e-3; two-sigma resolution",
    )


_CURVE_LABELS = {
    "none": "no shaping",
    "half_phi0": r"$\Phi = 0.5\Phi_0$",
    "phi0": r"$\Phi = \Phi_0$",
}


def _with_outcome(records):
    return [r for r in records if r.get("outcome")]


def grid_tables(records):
    """The learning-curve figure's LaTeX (the PDF comes from ``report --figures``)."""
    records = _with_outcome(records)
    if not records:
        return []
    q = records[0]["outcome"]["quantities"]
    caption = (
        r"Sarsa(0) on the $10\times10$ grid of Ng, Harada \& Russell: steps per episode "
        rf"(median and interquartile band over {q['runs']} runs per condition, first trial of "
        r"the run), without shaping and with $\Phi = 0.5\Phi_0, \Phi_0$; dashed: the expected "
        r"steps of the optimal $\varepsilon$-greedy policy "
        rf"(\num{{{q['optimal_epsilon_greedy_steps']:.3g}}}), dotted: of the optimal policy "
        rf"(\num{{{q['optimal_steps']:.3g}}})."
    )

    return [
        (
            "shaping-learning-curves-figure",
            figure_input("shaping-learning-curves.pdf", caption),
        )
    ]


def grid_figures(records, directory):
    """Learning curves of the grid experiment, in the style of Ng et al.'s Figure 1."""
    import os

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullLocator

    records = _with_outcome(records)
    if not records:
        return []
    q = records[0]["outcome"]["quantities"]
    x = np.asarray(q["curve_episodes"])
    fig, ax = plt.subplots(figsize=(5.0, 3.4))
    for key, label in _CURVE_LABELS.items():
        lower, median, upper = (np.asarray(c) for c in q["curves"][key])
        (line,) = ax.plot(x, median, lw=1.2, label=label)
        ax.fill_between(x, lower, upper, color=line.get_color(), alpha=0.2, lw=0)
    ax.axhline(q["optimal_epsilon_greedy_steps"], color="black", ls="--", lw=0.8)
    ax.axhline(q["optimal_steps"], color="black", ls=":", lw=0.8)
    ax.set_xscale("log")
    ax.set_yscale("log")
    low, high = ax.get_ylim()
    ticks = [t for t in (10, 20, 30, 50, 100, 200, 500, 1000, 2000) if low <= t <= high]
    ax.yaxis.set_minor_locator(NullLocator())
    ax.set_yticks(ticks, [str(t) for t in ticks])
    ax.set_xlabel("episode")
    ax.set_ylabel("steps to goal")
    ax.legend(fontsize=7)
    fig.tight_layout()
    path = os.path.join(directory, "shaping-learning-curves.pdf")
    fig.savefig(path)
    plt.close(fig)
    return [path]


CLAIMS = [
    Claim(
        id="ng-harada-russell-grid",
        title="Shaping speeds up Sarsa on the 10x10 grid and keeps where it ends",
        statement=r"\text{early: } E_{0.5\Phi_0} \le E_{none}/2,\ E_{\Phi_0} \le E_{0.5\Phi_0};\ "
        r"\hat\pi = \pi^* \text{ on} \ge 95\% \text{ of states (resolution)}",
        source="Ng, Harada & Russell 1999, ICML, section 4 (10x10 grid)",
        hypotheses="Sarsa(0), epsilon = 0.1, alpha = 0.2, gamma = 1, Q0 = 0, 2000 episodes, "
        "20 runs per condition; potential-based shaping with Phi(goal) = 0",
        expect="holds",
        sample=sample_grid_experiment,
        evaluate=grid_margin,
        trials=budgets(1, 3, 10),
        sizes=budgets({"seeds": 20}, {"seeds": 20}, {"seeds": 50}),
        margin_units="min(1 - 2 l_half / u_none, 1 - l_phi0 / u_half, "
        "(upper bound of the median agreement - 0.95) / 0.05)",
        report_columns=[
            ("early, none", "early_median_none"),
            ("early, 0.5 Phi0", "early_median_half_phi0"),
            ("early, Phi0", "early_median_phi0"),
            ("agreement, none", "agreement_none"),
            ("agreement, Phi0", "agreement_phi0"),
            ("exact sets, none", "exact_agreement_none"),
        ],
        level=GRID_LEVEL,
        refutes="order-statistic bounds show the early steps out of order (0.5 Phi0 above half of"
        " none, or Phi0 above 0.5 Phi0), or the upper bound of a median agreement below "
        "0.95",
        family="shaping",
        tables=grid_tables,
        figures=grid_figures,
    ),
    Claim(
        id="ng-harada-russell-grid-non-potential",
        title="A non-potential shaping term changes where Sarsa ends on the grid",
        statement=r"F = 3\cdot[\text{closer}] \not\Rightarrow "
        r"\hat\pi = \pi^* \text{ on} \ge 95\% \text{ of states}",
        source="Ng, Harada & Russell 1999 (the bicycle, after Randlov & Alstrom 1998)",
        hypotheses="drops potential-basedness: +3 per move closer to the goal (a positive "
        "two-step cycle), time limit 60 steps",
        expect="fails",
        sample=sample_grid_experiment,
        evaluate=grid_non_potential_margin,
        trials=budgets(1, 3, 10),
        sizes=budgets(
            {"seeds": 20, "conditions": 1},
            {"seeds": 20, "conditions": 1},
            {"seeds": 50, "conditions": 1},
        ),
        margin_units="(upper bound of the median agreement - 0.95) / 0.05",
        report_columns=[
            ("agreement", "agreement"),
            ("exact sets", "exact_agreement"),
            ("late truncated", "late_truncated"),
            ("P(T > 60), unshaped", "p_unshaped_truncated"),
        ],
        family="shaping",
    ),
]
