r"""Claims on options (Sutton, Precup & Singh 1999): planning with options and primitives
recovers the optimal value, hallway options plan the rooms in two iterations, options alone
can be suboptimal, SMDP Q-learning reaches the goal sooner with options, and intra-option
Q-learning approaches the option values without executing the options.

What was checked against the source: the rooms' dynamics, rewards and discount, the hallway
options, the planning results (one cell per iteration with primitives, every state after
the second iteration with hallway options for a hallway goal) and the SMDP Q-learning
experiment's settings (ε = 0.1, start in the upper-left corner, α = 1/8 except 1/16 for H
with G1 and 1/4 for A ∪ H with G2) follow the paper, whose full text was read when these
claims were specified (not again when they were written); the layout follows public
reimplementations (:mod:`theory.options`), and the goal cells G1 (a hallway) and G2 (a room
cell) are chosen here, not read off the paper's figure. The option models are exact (sparse
linear solves), so the planning claims compare exact quantities, with tolerances from the
certified stopping rules; the learning claims decide with distribution-free intervals for
medians over independent runs, at a stated level for the whole claim.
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
from solvers.options import (
    intra_option_q_learning,
    intra_option_value_iteration,
    option_policy_value,
    option_values,
    smdp_q_learning,
    smdp_value_iteration,
)
from theory.bounds import discounted_return_range, median_lower_bound, median_upper_bound
from theory.options import (
    HALLWAYS,
    Option,
    four_rooms,
    hallway_options,
    primitive_options,
)

ROOM_CELLS_G2 = ((9, 9), (3, 3), (2, 9), (9, 3))  # one cell inside each room (G2 kind)
START = (1, 1)  # the upper-left corner, the paper's start


def _random_options(rng, mdp, n):
    S, A = mdp.n_states, mdp.n_actions
    options = []
    for i in range(n):
        pi = rng.random((S, A)) + 0.05
        init = rng.random(S) < 0.6
        init[rng.integers(S)] = True
        options.append(
            Option(
                initiation=init,
                policy=pi / pi.sum(axis=1, keepdims=True),
                termination=rng.uniform(0.1, 1.0, S),
                name=f"random {i}",
            )
        )
    return options


def sample_options_instance(rng, max_states=15, rooms_share=0.4):
    if rng.random() < rooms_share:
        if rng.random() < 0.5:
            goal, family = tuple(HALLWAYS[str(rng.choice(list(HALLWAYS)))]), "rooms-G1"
        else:
            goal, family = ROOM_CELLS_G2[int(rng.integers(4))], "rooms-G2"
        domain = four_rooms(goal)
        return {"family": family, "mdp": domain.mdp, "options": hallway_options(domain)}
    mdp = random_mdp_with_every_action(
        rng, min_states=3, max_states=max_states, gammas=(0.5, 0.9, 0.99)
    )
    return {
        "family": "random",
        "mdp": mdp,
        "options": _random_options(rng, mdp, int(rng.integers(1, 5))),
    }


SMDP_VI_TOL = 1e-10  # the accuracy asked of SMDP value iteration (its default tol)


def smdp_promise(mdp, exact):
    r"""What SMDP value iteration at ``tol = SMDP_VI_TOL`` promises on ``mdp``: its stopping rule
    gives :math:`\lVert V - V^*_O\rVert \le (\text{residual}\cdot m + 2\rho)/(1 - m) \le
    \text{tol} + 2\rho/(1-\gamma)`, the modulus :math:`m = \max_s E[\gamma^\tau]` being at most
    :math:`\gamma`, with :math:`\rho` a backup's round-off, :math:`(k + 2)u(|r| + |p||V|)` for
    rows of :math:`k \le S` entries: at most :math:`2(S + 2)u\,\text{scale}` with ``scale`` the
    larger of 1, :math:`\max|V^*|` and :math:`\max|R|/(1-\gamma)` (which bound an option
    model's reward and the values). So ``tol`` plus :math:`10 S\,\varepsilon\,\text{scale}/(1 -
    \gamma)` (:math:`\varepsilon = 2u`), computed from the model and the reference :math:`V^*`
    alone, never from the answer under test (whose own certificate is held to it)."""
    scale = max(1.0, float(np.abs(exact.V).max()), mdp.reward_bound / (1 - mdp.gamma))
    return SMDP_VI_TOL + 10 * mdp.n_states * np.finfo(float).eps * scale / (1 - mdp.gamma)


def primitives_recover_margin(instance):
    r"""The SMDP fixed point over the primitive actions and the options equals the primitive
    :math:`V^*`: every option's value is a value of some (non-Markov) policy, so the options
    cannot raise it, and the primitives attain it. Tolerance: SMDP value iteration's promise
    (:func:`smdp_promise`) plus :math:`V^*`'s certified bound (policy iteration); part
    ``certificate_within_promise`` holds the solve's own ``value_error_bound`` to that promise
    (a tolerance read from the answer under test would widen with any error it reports)."""
    mdp, options = instance["mdp"], instance["options"]
    smdp = smdp_value_iteration(mdp, primitive_options(mdp) + options, tol=SMDP_VI_TOL)
    exact = optimal_solution(mdp)
    gap = float(np.abs(smdp.V - exact.V).max())
    promise = smdp_promise(mdp, exact)
    tol = promise + exact.value_error_bound
    margin, parts = margin_parts(
        statement=within(gap, tol),
        certificate_within_promise=within(smdp.value_error_bound, promise),
    )
    return Outcome(
        margin=margin,
        quantities={
            "family": instance["family"],
            "n_states": mdp.n_states,
            "options": len(options),
            "gap": gap,
            "iterations": smdp.iterations,
            "value_error_bound": smdp.value_error_bound,
            "parts": parts,
        },
        tolerance=tol,
        tolerance_note="SMDP value iteration's promise + V*'s certified bound",
    )


def sample_hallway_goal(rng):
    name = str(rng.choice(sorted(HALLWAYS)))
    return {"family": f"G1-{name}", "goal": HALLWAYS[name]}


def two_iterations_margin(instance):
    r"""With hallway options only and the goal in a hallway, two sweeps of SMDP value iteration
    from :math:`V_0 = 0` give every non-goal state a positive value :math:`V_2`, and the option
    policy greedy for :math:`V_2` is optimal among option policies (its exact value equals the
    fixed point :math:`V^*_H`; the values themselves are not yet accurate: an option started in
    a hallway stops there after a slip, so :math:`V_2` is off by up to 12 % of the maximum),
    while two sweeps with the primitive actions leave every state more than two
    steps from the goal at 0 (their support grows by one cell per sweep).

    Tolerance for optimality: the fixed point's promise (:func:`smdp_promise`, with the
    primitive :math:`V^*` as the scale: the option values are at most it) plus the round-off of
    the direct solve of the greedy policy's value, :math:`10Su\max|V|` over its condition
    :math:`1/(1-\gamma)`; the support parts are exact (a value is 0 or not). Part
    ``certificate_within_promise`` holds the fixed point's own bound to its promise, and
    ``two_sweeps_bound`` holds the bound reported after two sweeps,
    :math:`m\lVert V_2 - V_1\rVert/(1-m)`, to what it claims: it covers
    :math:`\lVert V_2 - V^*_H\rVert` (within the fixed point's promise and a backup's
    round-off). Part ``reported_residual``: the last change that bound is made of, against
    :math:`\lVert V_2 - V_1\rVert_\infty` recomputed from the sweeps' history (one
    subtraction's rounding): a residual computed too large only loosened the bound, which
    ``two_sweeps_bound`` cannot see."""
    domain = four_rooms(instance["goal"])
    mdp, H = domain.mdp, hallway_options(domain)
    exact = optimal_solution(mdp)
    promise = smdp_promise(mdp, exact)
    fixed = smdp_value_iteration(mdp, H, tol=SMDP_VI_TOL)
    two = smdp_value_iteration(mdp, H, sweeps=2)
    # a sweep's option is greedy for the values it started from: greedy(V_2) is the third's
    greedy_value = option_policy_value(mdp, H, smdp_value_iteration(mdp, H, sweeps=3).option)
    S = mdp.n_states
    non_goal = np.arange(S) != domain.goal
    roundoff = (
        10 * S * np.finfo(float).eps * max(1.0, float(np.abs(exact.V).max())) / (1 - mdp.gamma)
    )
    tol = promise + roundoff
    primitive = smdp_value_iteration(mdp, primitive_options(mdp), sweeps=2)
    distance = _grid_distance(domain)
    far = distance > 2
    margin, parts = margin_parts(
        statement=within(float(np.abs(greedy_value - fixed.V).max()), tol),
        certificate_within_promise=within(fixed.value_error_bound, promise),
        two_sweeps_bound=within(
            float(np.abs(two.V - fixed.V).max()), two.value_error_bound + promise + roundoff
        ),
        reported_residual=within(
            abs(two.bellman_residual - float(np.abs(two.history[2] - two.history[1]).max())),
            2 * np.finfo(float).eps * float(np.abs(two.history[1:]).max()),
        ),
        every_state_valued=1.0 if (two.V[non_goal] > 0).all() else -1.0,
        primitives_one_cell_per_sweep=1.0 if (primitive.V[far] == 0).all() else -1.0,
    )
    return Outcome(
        margin=margin,
        quantities={
            "family": instance["family"],
            "valued_after_two_options": int((two.V > 0).sum()),
            "valued_after_two_primitives": int((primitive.V > 0).sum()),
            "value_error_after_two": float(np.abs(two.V - fixed.V).max() / fixed.V.max()),
            "margin_parts": parts,
        },
        tolerance=tol,
        tolerance_note="certified bound of the fixed point + round-off of one solve",
    )


def _grid_distance(domain):
    """Shortest-path distance (moves) of every state to the goal on the free cells."""
    from collections import deque

    cells, index = domain.cells, domain.index
    distance = np.full(len(cells), np.inf)
    distance[domain.goal] = 0
    queue = deque([domain.goal])
    while queue:
        s = queue.popleft()
        r, c = cells[s]
        for dr, dc in ((-1, 0), (0, 1), (1, 0), (0, -1)):
            t = index.get((r + dr, c + dc))
            if t is not None and distance[t] == np.inf:
                distance[t] = distance[s] + 1
                queue.append(t)
    return distance


def sample_room_goal(rng):
    cell = ROOM_CELLS_G2[int(rng.integers(4))]
    return {"family": "G2", "goal": cell}


def options_only_margin(instance):
    r"""Statement under test: planning with the hallway options alone (no primitive actions)
    reaches the primitive optimum at the start (the upper-left corner). With the goal inside a
    room, hallway options only stop at hallways, so the goal is reached only by accident and
    :math:`V^*_H < V^*`. Margin :math:`(V^*_H(s_0) - V^*(s_0) + \text{tol})/V^*(s_0)`, ``tol``
    the two certified bounds; expected negative."""
    domain = four_rooms(instance["goal"])
    mdp = domain.mdp
    options_only = smdp_value_iteration(mdp, hallway_options(domain))
    exact = optimal_solution(mdp)
    s0 = domain.index[START]
    tol = options_only.value_error_bound + exact.value_error_bound
    return Outcome(
        margin=(options_only.V[s0] - exact.V[s0] + tol) / exact.V[s0],
        quantities={
            "family": "G2",
            "options_only": float(options_only.V[s0]),
            "optimal": float(exact.V[s0]),
        },
        tolerance=tol,
        tolerance_note="certified bounds of both solves",
    )


def propagation_tables(records):
    """The value-propagation figure's LaTeX (the PDF comes from ``report --figures``)."""
    from checks.latex import figure_input

    return [
        (
            "rooms-value-propagation-figure",
            figure_input(
                "rooms-value-propagation.pdf",
                r"Four rooms, goal in the east hallway: $V_k$ after $k = 0, 1, 2$ sweeps of "
                r"synchronous value iteration with the primitive actions (top) and with the "
                r"eight hallway options (bottom); walls in blue, value 0 in white, the goal in "
                r"black.",
                width="0.9",
            ),
        )
    ]


def propagation_figures(records, directory):
    """Heat maps of the values after sweeps 0, 1, 2 with primitives and with hallway options
    (computed from the solvers when the report is generated, like the paper's figure)."""
    import os

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    domain = four_rooms(HALLWAYS["east"])
    mdp = domain.mdp
    runs = {
        "primitive actions": smdp_value_iteration(mdp, primitive_options(mdp), sweeps=2),
        "hallway options": smdp_value_iteration(mdp, hallway_options(domain), sweeps=2),
    }
    top = max(float(r.history.max()) for r in runs.values())
    fig, axes = plt.subplots(2, 3, figsize=(7.0, 4.8))
    for row, (label, run) in enumerate(runs.items()):
        for k in range(3):
            grid = np.full((13, 13), np.nan)
            for s, (r, c) in enumerate(domain.cells):
                grid[r, c] = run.history[k][s]
            grid[domain.cells[domain.goal]] = top  # the goal, shown at the top of the scale
            ax = axes[row, k]
            ax.set_facecolor("#1f3b73")  # walls
            ax.imshow(grid, cmap="Greys", vmin=0.0, vmax=top)
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_title(f"{label}, k = {k}", fontsize=7)
    fig.tight_layout()
    path = os.path.join(directory, "rooms-value-propagation.pdf")
    fig.savefig(path)
    plt.close(fig)
    return [path]


CLAIM_LEVEL = 1e-3


def sample_rollouts(rng, alpha=CLAIM_LEVEL, rollouts=2000):
    """An option of an instance of ``sample_options_instance``, a start state in its initiation
    set, and the seed of its Monte-Carlo rollouts."""
    instance = sample_options_instance(rng, max_states=8)
    options = instance["options"]
    option = options[int(rng.integers(len(options)))]
    starts = np.flatnonzero(option.initiation)
    return {
        "family": instance["family"],
        "mdp": instance["mdp"],
        "option": option,
        "start": int(rng.choice(starts)),
        "rollouts": rollouts,
        "seed": int(rng.integers(2**31)),
        "alpha": alpha,
    }


def _rollouts(mdp, option, start, n, rng):
    """``n`` executions of ``option`` from ``start``: the discounted return and the discounted
    indicator ``gamma^tau [s_tau = s']`` of each."""
    S, A = mdp.n_states, mdp.n_actions
    P = mdp.P.toarray()
    pi = np.asarray(option.policy)
    returns = np.zeros(n)
    stops = np.zeros((n, S))
    for i in range(n):
        s, discount, total = start, 1.0, 0.0
        while True:
            a = int(pi[s]) if pi.ndim == 1 else int(rng.choice(A, p=pi[s]))
            total += discount * mdp.R[s, a]
            s = int(rng.choice(S, p=P[s * A + a]))
            discount *= mdp.gamma
            if rng.random() < option.termination[s]:
                break
        returns[i] = total
        stops[i, s] = discount
    return returns, stops


def model_simulation_margin(instance):
    r"""The exact multi-time model of an option (one sparse solve) agrees with Monte-Carlo
    executions of the option: the mean discounted return estimates :math:`r^o_s`, and for each
    :math:`s'` the mean of :math:`\gamma^\tau[s_\tau = s']` estimates :math:`p^o_{ss'}`.

    Tolerance (Hoeffding, exact for bounded i.i.d. samples): a mean of :math:`N` samples in an
    interval of width :math:`w` is within :math:`w\sqrt{\log(2/\alpha')/(2N)}` of its
    expectation with probability at least :math:`1 - \alpha'`; the returns lie in
    :math:`[\min(\min R, 0), \max(\max R, 0)]/(1-\gamma)`
    (:func:`theory.bounds.discounted_return_range`: an option runs one step or many, so with
    rewards of one sign the narrower :math:`[\min R, \max R]/(1-\gamma)` is not an almost-sure
    range, and for a constant reward it has width 0), the indicators in :math:`[0, 1]`. The
    trial's level ``alpha`` (the claim's level over its trials) is split over the :math:`1 + S`
    means (Bonferroni), so the whole claim fails a true model with probability at most its
    level.
    Margin: the smallest :math:`1 - |\text{mean} - \text{model}|/\text{half-width}`."""
    from solvers.options import option_model

    mdp, option, start = instance["mdp"], instance["option"], instance["start"]
    n = instance["rollouts"]
    rng = np.random.default_rng(instance["seed"])
    model = option_model(mdp, option)
    returns, stops = _rollouts(mdp, option, start, n, rng)
    S = mdp.n_states
    alpha = instance["alpha"] / (1 + S)
    lo, hi = discounted_return_range(mdp.R, mdp.gamma)
    spread = hi - lo
    half = np.sqrt(np.log(2 / alpha) / (2 * n))
    reward_part = within(abs(returns.mean() - model.reward[start]), spread * half)
    p_row = model.transition[[start]].toarray()[0]
    stop_part = min(
        within(abs(m - p), half) for m, p in zip(stops.mean(axis=0), p_row, strict=True)
    )
    margin, parts = margin_parts(reward=reward_part, stopping=stop_part)
    return Outcome(
        margin=margin,
        quantities={
            "family": instance["family"],
            "n_states": S,
            "rollouts": n,
            "model_reward": float(model.reward[start]),
            "mean_return": float(returns.mean()),
            "margin_parts": parts,
        },
        tolerance=spread * half,
        tolerance_note="Hoeffding half-widths at the trial's level over 1 + S means",
    )


LEARNING_GOALS = {"G1": HALLWAYS["east"], "G2": (9, 10)}
LEARNING_SETS = ("A", "H", "A+H")
# the paper's step sizes: 1/8, except 1/16 for (H, G1) and 1/4 for (A+H, G2)
LEARNING_ALPHA = {
    ("G1", "A"): 1 / 8,
    ("G1", "H"): 1 / 16,
    ("G1", "A+H"): 1 / 8,
    ("G2", "A"): 1 / 8,
    ("G2", "H"): 1 / 8,
    ("G2", "A+H"): 1 / 4,
}
EARLY_EPISODES = 10
OPTIONS_SPEEDUP = 2.5
# the decision's runs: only their first EARLY_EPISODES episodes are learned (a seventh of a
# whole run's steps), so that the bounds separate the speed-up of the hallway options from the
# 1.6-1.7 of options that stop after every step (the 20 runs of the curves did not)
DECISION_RUNS = 80
DECIDED_SETS = ("A", "A+H")


def sample_learning_experiment(rng, alpha=CLAIM_LEVEL, runs=20, episodes=1000):
    """One repetition of the rooms learning experiment: a learner seed per goal, option set and
    run of the learning curves (``runs`` of ``episodes`` episodes), a seed per goal, decided
    set and run of the decision (``DECISION_RUNS`` runs of ``EARLY_EPISODES`` episodes, at
    least as many as the trial's level needs), and the trial's level."""
    seeds = rng.integers(2**63, size=(len(LEARNING_GOALS), len(LEARNING_SETS), runs))
    decided = runs_for_level(DECISION_RUNS, alpha / 4)
    decision = rng.integers(2**63, size=(len(LEARNING_GOALS), len(DECIDED_SETS), decided))
    return {
        "runs": runs,
        "episodes": episodes,
        "seeds": seeds.tolist(),
        "decision_runs": decided,
        "decision_seeds": decision.tolist(),
        "alpha": alpha,
    }


def _option_sets(domain):
    A, H = primitive_options(domain.mdp), hallway_options(domain)
    return {"A": A, "H": H, "A+H": A + H}


def _learning_curve_episodes(episodes):
    """Episodes (1-based) at which the curves are kept: the first 20, then log-spaced."""
    head = np.arange(1, min(episodes, 20) + 1)
    tail = np.geomspace(20, episodes, 40).astype(np.int64) if episodes > 20 else []
    return np.unique(np.concatenate([head, tail])).astype(np.int64)


def _episode_steps(domain, options, goal, name, seeds, episodes):
    """Primitive steps of every episode of SMDP Q-learning with ``options``, one row per seed
    (the paper's settings: its step size for the goal and option set, epsilon 0.1, start in
    the upper-left corner)."""
    return np.array(
        [
            smdp_q_learning(
                domain.mdp,
                options,
                episodes=episodes,
                rng=np.random.default_rng(seed),
                alpha=LEARNING_ALPHA[goal, name],
                epsilon=0.1,
                start=domain.index[START],
                terminal=[domain.goal],
            ).steps
            for seed in seeds
        ]
    )


def faster_with_options_margin(instance):
    r"""SMDP Q-learning on the rooms (Sutton, Precup & Singh 1999, Figure 6): ε = 0.1, the
    paper's step sizes, Q0 = 0, γ = 0.9, start in the upper-left corner, goals G1 (the east
    hallway) and G2 (a cell of the lower-right room off every hallway option's path, chosen
    here), with the primitive actions A, the hallway options H and A ∪ H, independent runs per
    condition. Greedy ties are broken uniformly at random (the paper does not say how; with
    ties to the first action a zero-initialized learner walks into the upper wall).

    Statement, for each goal: the median over runs of the mean primitive steps per episode in
    the first 10 episodes with A ∪ H is at most 1/2.5 of that with A alone. The paper's Figure
    6 shows the options learning much faster; the factor 2.5 is this claim's quantitative
    reading of "much", and it is a choice, made from measurements: the rooms are one fixed
    domain, so the two medians are fixed numbers, measured at ratios 9.2 (G1) and 3.6 (G2);
    options that stop after every step (the loop confusing an option with its first action)
    still act as eight directed primitive actions and speed learning up 1.6-1.7 times, so the
    qualitative "faster" cannot see that bug, and 2.5 lies between the two. Refuted, as every
    sampled claim is (``docs/statistics.md``), only when the data show the opposite at the
    trial's level: a distribution-free lower bound :math:`\ell_{A\cup H}` for the median with
    options above :math:`1/2.5` of the upper bound :math:`u_A` for the median without (order
    statistics, ``theory.bounds.median_lower_bound`` and ``median_upper_bound``), from
    ``DECISION_RUNS`` runs of the first 10 episodes each, independent of the runs of the
    curves. Level: the claim has level :math:`10^{-3}` as a whole, a trial decides at
    :math:`10^{-3}/n_{trials}`, split over its four one-sided bounds (two goals × two
    conditions); the runs are at least what that level needs. Margin: the smaller over the
    goals of :math:`1 - 2.5\,\ell_{A\cup H}/u_A`. H alone is run for the learning-curve
    figure (and reported), not decided on."""
    E = instance["episodes"]
    keep = _learning_curve_episodes(E)
    q = {"runs": instance["runs"], "episodes": E, "curve_episodes": keep.tolist()}
    separations = {}
    for (kind, goal), goal_seeds, decision_seeds in zip(
        LEARNING_GOALS.items(), instance["seeds"], instance["decision_seeds"], strict=True
    ):
        domain = four_rooms(goal)
        intervals, curves = {}, {}
        option_sets = _option_sets(domain)
        for name, seeds in zip(option_sets, goal_seeds, strict=True):
            steps = _episode_steps(domain, option_sets[name], kind, name, seeds, E)
            q[f"late_{kind}_{name}"] = float(np.median(steps[:, -100:].mean(axis=1)))
            curves[name] = np.percentile(steps[:, keep - 1], [25, 50, 75], axis=0).round(1).tolist()
        for name, seeds in zip(DECIDED_SETS, decision_seeds, strict=True):
            early = _episode_steps(
                domain, option_sets[name], kind, name, seeds, EARLY_EPISODES
            ).mean(axis=1)
            intervals[name] = (
                median_lower_bound(early, instance["alpha"] / 4),
                median_upper_bound(early, instance["alpha"] / 4),
            )
            q[f"early_{kind}_{name}"] = float(np.median(early))
        upper_A, lower_AH = intervals["A"][1], intervals["A+H"][0]
        separations[kind] = 1.0 - OPTIONS_SPEEDUP * lower_AH / upper_A
        q[f"early_interval_{kind}_A"] = list(intervals["A"])
        q[f"early_interval_{kind}_A+H"] = list(intervals["A+H"])
        q[f"curves_{kind}"] = curves
    margin, parts = margin_parts(**{f"goal_{k}": v for k, v in separations.items()})
    q["margin_parts"] = parts
    return Outcome(
        margin=margin,
        quantities=q,
        tolerance=instance["alpha"],
        tolerance_note="order-statistic bounds for the medians, four per trial, refuting a "
        "speed-up of 2.5",
    )


INTRA_GOAL = LEARNING_GOALS["G2"]
INTRA_CHECKPOINTS = (16, 4, 1)  # the errors are read after E/16, E/4 and E episodes
# steps n^-0.7: fluctuations of size sqrt(alpha_n) = n^-0.35, over 4 times the visits (the
# decision reads E/4 and E: a learner with a biased target has stalled by E/4)
INTRA_ASYMPTOTIC_RATIO = 4**-0.35
INTRA_VI_TOL = 1e-10  # the accuracy asked of intra-option value iteration


def sample_intra_experiment(rng, alpha=CLAIM_LEVEL, runs=20, episodes=256):
    return {
        "runs": runs_for_level(runs, alpha),
        "episodes": episodes,
        "seeds": rng.integers(2**63, size=runs_for_level(runs, alpha)).tolist(),
        "alpha": alpha,
    }


def _expected_target_fixed_point(mdp, options, terminal, *, tol, max_sweeps=2000):
    r"""The fixed point of intra-option Q-learning's *expected* update under random actions,
    built from the learner's own target (``solvers._compiled.intra_target``, the formula under
    test): a deterministic option :math:`o` is updated at :math:`s` when the action drawn is
    :math:`\pi_o(s)`, toward :math:`E_{s'}[\text{target}(R(s, \pi_o(s)), \gamma,
    \beta_o(s'), Q(s', o), \max_{o' \ni s'}Q(s', o'))]` (the reward alone at a terminal
    :math:`s'`), so its stationary point solves :math:`Q = F(Q)` for that expectation.
    Iterated from 0 until a sweep changes :math:`Q` by at most ``tol`` (at most
    ``max_sweeps``: a correct target contracts by :math:`\gamma = 0.9` a sweep and needs about
    300; a target that does not contract stops there, and the caller's tolerance, which adds
    :math:`\gamma\,\text{change}/(1-\gamma)`, stays honest). Returns ``(Q, change)``, the
    last sweep's change."""
    from solvers import options as option_learners

    _intra_target = option_learners._compiled.intra_target
    S, A = mdp.n_states, mdp.n_actions
    P = mdp.P.toarray().reshape(S, A, S)
    policies = np.column_stack([np.asarray(o.policy, dtype=np.int64) for o in options])
    beta = np.column_stack([np.asarray(o.termination, dtype=float) for o in options])
    startable = np.column_stack([np.asarray(o.initiation, dtype=bool) for o in options])
    rows = np.arange(S)[:, None]
    moves = P[rows, policies]  # (S, n, S'): the successor distribution of each option's action
    rewards = mdp.R[rows, policies]  # (S, n)
    going = ~np.asarray(terminal, dtype=bool)
    Q = np.zeros(policies.shape)
    change = np.inf
    for _ in range(max_sweeps):
        best = np.where(startable, Q, -np.inf).max(axis=1)
        best = np.where(np.isfinite(best), best, 0.0)
        continuation = _intra_target(0.0, mdp.gamma, beta, Q, best[:, None])  # (S', n)
        continuation = np.where(going[:, None], continuation, 0.0)
        new = rewards + np.einsum("snt,tn->sn", moves, continuation)
        change = float(np.abs(new - Q).max())
        Q = new
        if change <= tol:
            break
    return Q, change


def intra_option_margin(instance):
    r"""Intra-option Q-learning of the eight hallway options on the rooms with goal G2, from
    experience of uniformly random primitive actions, so that the options are never executed
    (the paper's intra-option experiment learns the hallway options' values this way; its step
    size and run lengths were not re-read and are fixed here): starts uniform over the states,
    :math:`\alpha_n = n^{-0.7}` in the visits :math:`n` of :math:`(s, o)` (Σα = ∞, Σα² < ∞).

    Two statements.

    (a) Exact: the fixed point of the intra-option Bellman operator (the learner's expected
    update, ``solvers.options.intra_option_value_iteration``) equals the SMDP option values
    :math:`r^o_s + \sum_{s'}p^o_{ss'}V^*_H(s')` from the exact option models, on every
    initiation pair. Tolerance: the SMDP solve's certified bound (:math:`\sum_{s'}p^o_{ss'}
    \le \gamma` carries it at most once), the intra-option solve's *promise* (its ``tol``,
    ``INTRA_VI_TOL``, plus the round-off :math:`10Su\max(1, |Q|)/(1-\gamma)` of a backup,
    not the bound it reports), plus the round-off of the models' direct solves, the same
    :math:`10Su\max(1, |Q|)/(1-\gamma)`; and the bound the intra-option solve reports must
    be within its promise (an inflated certificate, a round-off term without its :math:`u`,
    once widened this tolerance and held).

    (b) Learning approaches it: with :math:`e` the root-mean-square error over the initiation
    pairs after :math:`E/4` and :math:`E` episodes (and :math:`E/16`, reported), the median
    run's ratio :math:`e_E/e_{E/4}` is at most :math:`\tau = \sqrt\rho`, refuted when its
    lower confidence bound :math:`\ell` (``checks.references.convergence_toward_zero``)
    exceeds it, with :math:`\rho = 4^{-0.35} = 0.62` the ratio by which the fluctuations of
    stochastic approximation (of size :math:`\sqrt{\alpha_n}` in the visits, which grow in
    proportion to the episodes under the fixed behaviour) shrink over 4 times the experience
    (measured: median ratios 0.57-0.58). A learner with a wrong target stalls at its bias,
    ratio near 1 once the bias dominates its noise; the later pair of checkpoints shows a
    stall sooner than :math:`E/16` and :math:`E` did. The claim has level :math:`10^{-3}` as a
    whole, a trial decides at :math:`10^{-3}/n_{trials}`.

    (a') The learner's own target, exactly: the fixed point of its expected update under the
    random behaviour (:func:`_expected_target_fixed_point`, built from the target function the
    learner calls) equals the same option values, within (a)'s tolerance plus the iteration's
    distance to its fixed point, :math:`\gamma\,\text{change}/(1-\gamma)`. A wrong target (a
    dropped discount, a continuation that ignores :math:`\beta`) moves that fixed point while
    its bias, a few hundredths of the values, can hide in the learner's noise at this budget:
    the target without the discount stalls at median errors 0.068, 0.034, 0.034 and was not
    refuted by (b) even with 60 runs (median ratio 0.89, lower bound 0.77 against
    :math:`\tau = 0.78`); (a') catches it on every trial.

    Margin: the smallest of (a), (a') as :math:`1 - \text{gap}/\text{tol}` and (b)
    :math:`1 - \ell/\tau`."""
    domain = four_rooms(INTRA_GOAL)
    mdp, H = domain.mdp, hallway_options(domain)
    smdp = smdp_value_iteration(mdp, H)
    exact = option_values(mdp, H, smdp.V)
    startable = ~np.isnan(exact)
    intra = intra_option_value_iteration(mdp, H, tol=INTRA_VI_TOL)
    gap = float(np.abs(intra.Q[startable] - exact[startable]).max())
    terminal = np.zeros(mdp.n_states, dtype=bool)
    terminal[domain.goal] = True
    scale = max(1.0, float(np.abs(exact[startable]).max()))
    expected, change = _expected_target_fixed_point(
        mdp, H, terminal, tol=1e-13 * scale * (1 - mdp.gamma)
    )
    expected_gap = float(np.abs(expected[startable] - exact[startable]).max())
    S = mdp.n_states
    roundoff = 10 * S * np.finfo(float).eps * scale / (1 - mdp.gamma)
    # the intra-option solve's promise, not its own certificate: a tolerance read from the
    # answer under test would widen with any error it reports
    promise = INTRA_VI_TOL + roundoff
    tol = promise + smdp.value_error_bound + roundoff
    E = instance["episodes"]
    checkpoints = [E // c for c in INTRA_CHECKPOINTS]
    errors = []
    for seed in instance["seeds"]:
        trace = intra_option_q_learning(
            mdp,
            H,
            episodes=E,
            rng=np.random.default_rng(seed),
            behaviour="random-actions",
            alpha=_intra_step,
            terminal=[domain.goal],
            snapshots=checkpoints,
        )
        errors.append(
            [np.sqrt(np.mean((Q[startable] - exact[startable]) ** 2)) for Q in trace.snapshots]
        )
    errors = np.array(errors)
    learning, decision = convergence_toward_zero(
        errors[:, 1], errors[:, -1], instance["alpha"], INTRA_ASYMPTOTIC_RATIO
    )
    # the iterate is within gamma change / (1 - gamma) of the fixed point of a contraction
    expected_tol = tol + mdp.gamma * change / (1 - mdp.gamma)
    margin, parts = margin_parts(
        fixed_point=within(gap, tol),
        certificate_within_promise=within(intra.value_error_bound, promise),
        learners_target=within(expected_gap, expected_tol),
        toward_zero=learning,
    )
    return Outcome(
        margin=margin,
        quantities={
            "fixed_point_gap": gap,
            "learners_target_gap": expected_gap,
            "runs": len(instance["seeds"]),
            "episodes": E,
            "checkpoints": checkpoints,
            "median_errors": np.median(errors, axis=0).tolist(),
            **decision,
            "margin_parts": parts,
        },
        tolerance=tol,
        tolerance_note="certified bounds + model round-off; order-statistic bound for the median "
        "error ratio against the square root of the asymptotic ratio",
    )


def _intra_step(n):
    return n**-0.7


_SET_LABELS = {"A": "primitive actions $A$", "H": "hallway options $H$", "A+H": r"$A \cup H$"}


def learning_curve_tables(records):
    """The learning-curve figure's LaTeX (the PDF comes from ``report --figures``)."""
    from checks.latex import figure_input

    records = [r for r in records if r.get("outcome")]
    if not records:
        return []
    q = records[0]["outcome"]["quantities"]
    caption = (
        r"SMDP Q-learning on the four rooms, goal G1 (east hallway, left) and G2 (lower-right "
        rf"room, right): primitive steps per episode (median and interquartile band over "
        rf"{q['runs']} runs per option set, first trial of the run), with the primitive actions, "
        r"the hallway options and both; $\varepsilon = 0.1$, the paper's step sizes."
    )
    return [("rooms-learning-curves-figure", figure_input("rooms-learning-curves.pdf", caption))]


def learning_curve_figures(records, directory):
    """Learning curves of the rooms experiment, in the style of the paper's Figure 6."""
    import os

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    records = [r for r in records if r.get("outcome")]
    if not records:
        return []
    q = records[0]["outcome"]["quantities"]
    x = np.asarray(q["curve_episodes"])
    fig, axes = plt.subplots(1, 2, figsize=(7.0, 3.0), sharey=True)
    for ax, kind in zip(axes, LEARNING_GOALS, strict=True):
        for name, label in _SET_LABELS.items():
            lower, median, upper = (np.asarray(c) for c in q[f"curves_{kind}"][name])
            (line,) = ax.plot(x, median, lw=1.2, label=label)
            ax.fill_between(x, lower, upper, color=line.get_color(), alpha=0.2, lw=0)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("episode")
        ax.set_title(f"goal {kind}", fontsize=8)
    axes[0].set_ylabel("steps per episode")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    path = os.path.join(directory, "rooms-learning-curves.pdf")
    fig.savefig(path)
    plt.close(fig)
    return [path]


SOURCE = "Sutton, Precup & Singh 1999"

CLAIMS = [
    Claim(
        id="options-with-primitives-recover-optimal-value",
        title="Planning with primitives and options recovers the optimal value",
        statement=r"V^*_{A \cup O} = V^*",
        source=SOURCE,
        hypotheses="finite MDP, 0 <= gamma < 1, options that stop with probability 1",
        expect="holds",
        sample=sample_options_instance,
        evaluate=primitives_recover_margin,
        trials=budgets(12, 60, 250),
        strata=({"rooms_share": 1.0}, {"rooms_share": 0.0}),  # each family by trial index
        margin_units="1 - gap / tolerance",
    ),
    Claim(
        id="option-model-matches-simulation",
        title="The exact multi-time model of an option matches its executions",
        statement=r"r^o_s = E\bigl[\textstyle\sum_{k<\tau}\gamma^k r_{t+k}\bigr],\ "
        r"p^o_{ss'} = E\bigl[\gamma^\tau[s_\tau = s']\bigr]",
        source=SOURCE,
        hypotheses="finite MDP, 0 <= gamma < 1, an option that stops with probability 1",
        expect="holds",
        sample=sample_rollouts,
        evaluate=model_simulation_margin,
        trials=budgets(6, 30, 120),
        level=CLAIM_LEVEL,
        refutes="a Hoeffding interval around a Monte-Carlo mean (return or discounted stop) "
        "excludes the exact option model",
        margin_units="1 - deviation / Hoeffding half-width",
    ),
    Claim(
        id="hallway-options-plan-in-two-iterations",
        title="Hallway options plan the rooms in two iterations; primitives one cell per sweep",
        statement=r"\pi_{greedy}(V_2^{H}) \text{ optimal for } H,\ V_2^{H} > 0,\ "
        r"V_2^{A}(s) = 0 \text{ beyond two steps}",
        source=SOURCE + " (rooms, goal in a hallway)",
        hypotheses="the four-rooms domain, hallway options only, goal in a hallway",
        expect="holds",
        sample=sample_hallway_goal,
        evaluate=two_iterations_margin,
        trials=budgets(4, 8, 16),
        margin_units="1 - gap / tolerance",
        tables=propagation_tables,
        figures=propagation_figures,
    ),
    Claim(
        id="options-only-can-be-suboptimal",
        title="Hallway options alone are suboptimal for a goal inside a room",
        statement=r"V^*_H(s_0) = V^*(s_0)",
        source=SOURCE + " (rooms, goal inside a room)",
        hypotheses="drops the primitive actions: hallway options only, goal inside a room",
        expect="fails",
        sample=sample_room_goal,
        evaluate=options_only_margin,
        trials=budgets(4, 8, 16),
        margin_units="(V_H - V* + tolerance) / V*",
    ),
    Claim(
        id="smdp-q-learning-faster-with-options",
        title="SMDP Q-learning reaches the goal sooner with hallway options",
        statement=r"\operatorname{med}\,\overline{\text{steps}}_{1..10}(A \cup H) \le "
        r"\tfrac1{2.5}\operatorname{med}\,\overline{\text{steps}}_{1..10}(A)",
        source=SOURCE + " (rooms, Figure 6)",
        hypotheses="the four-rooms domain, goals G1 and G2, epsilon = 0.1, the paper's step "
        "sizes, Q0 = 0, start in the upper-left corner, 1000 episodes, 20 runs per condition",
        expect="holds",
        sample=sample_learning_experiment,
        evaluate=faster_with_options_margin,
        trials=budgets(1, 3, 10),
        sizes=budgets({"runs": 20}, {"runs": 20}, {"runs": 30}),
        level=CLAIM_LEVEL,
        refutes="the lower bound of the median early steps with options exceeds 1/2.5 of the "
        "upper bound without them, for either goal",
        margin_units="relative separation of the early-steps intervals (smaller goal)",
        report_columns=[
            ("G1 early, A", "early_G1_A"),
            ("G1 early, A+H", "early_G1_A+H"),
            ("G2 early, A", "early_G2_A"),
            ("G2 early, A+H", "early_G2_A+H"),
            ("G2 late, H", "late_G2_H"),
            ("G2 late, A+H", "late_G2_A+H"),
        ],
        tables=learning_curve_tables,
        figures=learning_curve_figures,
    ),
    Claim(
        id="intra-option-learning-converges",
        title="Intra-option Q-learning approaches the SMDP option values without executing them",
        statement=r"Q^{intra}_\infty = r^o + p^o V^*_H,\ "
        r"\operatorname{med}(e_{4t}/e_t) \le \sqrt{4^{-0.35}}",
        source=SOURCE + " (section 6, rooms)",
        hypotheses="Markov options with deterministic policies, every pair updated infinitely "
        "often (random primitive behaviour), sum alpha = inf, sum alpha^2 < inf",
        expect="holds",
        sample=sample_intra_experiment,
        evaluate=intra_option_margin,
        trials=budgets(1, 3, 10),
        sizes=budgets({"runs": 20}, {"runs": 20}, {"runs": 30, "episodes": 1024}),
        level=CLAIM_LEVEL,
        refutes="the lower confidence bound of the median error ratio exceeds sqrt(4^-0.35)",
        margin_units="min(1 - gap / tolerance, 1 - l / tau for the median error ratio)",
        report_columns=[("gap", "fixed_point_gap"), ("ratio bound", "ratio_lower_bound")],
    ),
]
