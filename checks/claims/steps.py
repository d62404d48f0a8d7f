r"""Claims on gradient, Newton and natural-gradient steps (derived here).

Under :math:`\theta = Ax + b` the gradient in ``x`` is :math:`A^\top\nabla f` and the Hessian
:math:`A^\top HA`, so a gradient step maps back to :math:`\theta + \alpha AA^\top\nabla f`
(equal to the step in :math:`\theta` only for orthogonal ``A``), while the Newton direction maps
back to :math:`H^{-1}\nabla f` exactly. Under a nonlinear :math:`\theta = h(x)` Newton picks up
:math:`\sum_i \partial_i f\,\nabla^2 h_i` and is not invariant.

Lecture errata: the Newton slide drops :math:`H^{-1}` in
":math:`(A^\top HA)^{-1}A^\top\nabla f = A^{-1}\nabla f`" (it is :math:`A^{-1}H^{-1}\nabla f`);
the gradient slide's ":math:`x^{(k+1)} = \theta^{(k+1)}`" means :math:`Ax^{(k+1)} =
\theta^{(k+1)}`; it says "descent" but writes :math:`+\alpha\nabla f` (we use ascent); the
Newton step is :math:`-H^{-1}\nabla f` for maximization too.

The test objective is :math:`f(\theta) = -\log\sum e^{M\theta + c} - \tfrac12\theta^\top
Q\theta`; its derivatives in :math:`\theta` are closed forms, those of :math:`f(h(x))` come
from CasADi's algorithmic differentiation of the composition, so each comparison is between two
independent computations.
"""

from __future__ import annotations

import numpy as np

from checks.claim import Claim, Outcome, budgets
from checks.references import margin_parts, within
from solvers.steps import (
    derivatives,
    gradient_step,
    log_sum_exp_objective,
    newton_step,
    steepest_ascent,
)
from theory.divergence import Categorical
from theory.mdp import UNIT_ROUNDOFF

U = UNIT_ROUNDOFF
# Clarabel runs at 1e-10 (relative, on the scale-free problem), IPOPT at 1e-12: an objective
# deficit delta on the unit ball is 1 - cos = delta; two orders of magnitude of slack.
STEEPEST_TOL = 1e-8


def _orthonormal(rng, n):
    Q, R = np.linalg.qr(rng.normal(size=(n, n)))
    return Q * np.sign(np.diag(R))


def sample_objective(rng, max_dim=6, orthogonal=False, max_condition=1e3):
    n = int(rng.integers(2, max_dim + 1))
    m = int(rng.integers(n, 2 * n + 2))
    M, c = rng.normal(size=(m, n)), rng.normal(size=m)
    B = rng.normal(size=(n, n))
    Q = 0.1 * B @ B.T + 0.1 * np.eye(n)
    if orthogonal:
        A = _orthonormal(rng, n)
    else:
        kappa = float(10 ** rng.uniform(np.log10(2), np.log10(max_condition)))
        s = kappa ** rng.random(n)
        s[0], s[-1] = 1.0, kappa
        A = (_orthonormal(rng, n) * s) @ _orthonormal(rng, n).T
    return {
        "M": M,
        "c": c,
        "Q": Q,
        "A": A,
        "b": rng.normal(size=n),
        "theta": rng.normal(size=n),
        "alpha": float(10 ** rng.uniform(-3, 0)),
        "orthogonal": orthogonal,
    }


def _composed(instance, h):
    """CasADi function x -> f(h(x))."""
    import casadi as ca

    M, c, Q = instance["M"], instance["c"], instance["Q"]
    n = M.shape[1]
    X = ca.SX.sym("x", n)
    T = h(X)
    z = ca.mtimes(ca.DM(M), T) + ca.DM(c)
    zmax = float(np.max(M @ instance["theta"] + c))  # a constant shift keeps exp in range
    value = -(zmax + ca.log(ca.sum1(ca.exp(z - zmax)))) - 0.5 * ca.dot(T, ca.mtimes(ca.DM(Q), T))
    return ca.Function("f_x", [X], [value])


def step_against_its_definition(instance, step, kind, step_size=1.0):
    r"""The parts that hold a step in :math:`\theta` to its own definition, with derivatives
    computed independently of the step (CasADi's algorithmic differentiation of :math:`f`,
    where the step used the closed forms): ``value``, the reported :math:`f(\theta)`;
    ``direction``, :math:`d = \alpha\nabla f` (``kind="gradient"``) or the residual of
    :math:`Hd = -\nabla f` (``kind="newton"``); ``point``, :math:`\theta^+ = \theta + d`. The
    invariance statements compare two steps made by the same function, so a bug shared by
    both (a lost step size, a slipped sign, a point that is not :math:`\theta + d`) cancels
    there and is seen here.

    Tolerances. Each side computes :math:`z = M\theta + c`, a softmax over ``k`` terms and
    products with :math:`M^\top` and ``Q``: entrywise errors of at most :math:`(k + n + 4)u`
    times the magnitudes involved, which are :math:`|f| + \max|z| + \tfrac12|\theta|^\top
    |Q||\theta| + 1` for the value, :math:`g_s = \max|M| + \max(|Q||\theta|)` for the gradient
    and :math:`\max|M|^2 + \max|Q|` for the Hessian; twice that for a difference of two
    computations, twice again as slack: :math:`4(k + n + 4)u` times each. A backward-stable
    symmetric solve leaves a residual of at most :math:`n u\lVert H\rVert\lVert d\rVert`
    (times 10); the point, one addition, :math:`2u(|\theta| + |d|)`."""
    M, c, Q, theta = instance["M"], instance["c"], instance["Q"], instance["theta"]
    k, n = M.shape
    value, gradient, hessian = derivatives(_composed(instance, lambda X: X), theta)
    d = step.direction
    z = M @ theta + c
    relative = 4 * (k + n + 4) * U
    value_tol = relative * (
        abs(value) + float(np.abs(z).max()) + 0.5 * np.abs(theta) @ np.abs(Q) @ np.abs(theta) + 1
    )
    gradient_tol = relative * (float(np.abs(M).max()) + float((np.abs(Q) @ np.abs(theta)).max()))
    if kind == "gradient":
        direction_error = float(np.abs(d - step_size * gradient).max())
        direction_tol = abs(step_size) * gradient_tol + 2 * U * float(np.abs(d).max())
    else:
        hessian_tol = relative * (float(np.abs(M).max()) ** 2 + float(np.abs(Q).max()))
        direction_error = float(np.abs(hessian @ d + gradient).max())
        direction_tol = (
            10 * n * U * np.linalg.norm(hessian, np.inf) * float(np.abs(d).max())
            + hessian_tol * float(np.abs(d).sum())
            + gradient_tol
        )
    point_error = float(np.abs(step.x - (theta + d)).max())
    point_tol = 2 * U * float((np.abs(theta) + np.abs(d)).max())
    return {
        "value": within(abs(step.value - value), value_tol),
        "direction": within(direction_error, direction_tol),
        "point": within(point_error, point_tol),
    }


def _gradient_mismatch(instance):
    f = log_sum_exp_objective(instance["M"], instance["c"], instance["Q"])
    A, b, theta, alpha = instance["A"], instance["b"], instance["theta"], instance["alpha"]
    import casadi as ca

    step_theta = gradient_step(f, theta, step_size=alpha)
    x = np.linalg.solve(A, theta - b)
    fx = _composed(instance, lambda X: ca.mtimes(ca.DM(A), X) + ca.DM(b))
    step_x = gradient_step(fx, x, step_size=alpha)
    mismatch = float(np.linalg.norm(A @ step_x.x + b - step_theta.x))
    n = theta.size
    cond = float(np.linalg.cond(A))
    scale = np.linalg.norm(theta) + np.linalg.norm(b) + alpha * np.linalg.norm(step_theta.gradient)
    # x = A^{-1}(theta - b) (backward stable: relative error n u cond(A)), A^T g and A x+:
    # each adds n u |A| times its operand
    tol = 8 * n * U * cond * np.linalg.norm(A, 2) * scale
    return mismatch, tol, cond, step_theta


def gradient_mismatch_margin(instance):
    r"""Measured :math:`\|Ax^+ + b - \theta^+\|` for one gradient step of size :math:`\alpha` in
    each coordinate system; the statement "they agree" holds within
    :math:`\tau = 8n\,u\,\mathrm{cond}(A)\|A\|(\|\theta\| + \|b\| + \alpha\|\nabla f\|)` (the
    round-off of the solve for ``x`` and of the two products). Margin :math:`1 - \text{mismatch}
    /\tau`; for non-orthogonal ``A`` the mismatch is :math:`\alpha\|(AA^\top - I)\nabla f\|`.

    For the rotation (a theorem), also the parts of :func:`step_against_its_definition`: the
    :math:`\theta`-step against :math:`\theta + \alpha\nabla f` with independent derivatives.
    A counterexample's margin is the mismatch alone (a part there could only make it look
    refuted)."""
    mismatch, tol, cond, step_theta = _gradient_mismatch(instance)
    step = float(np.linalg.norm(step_theta.direction))
    parts = {"statement": 1 - mismatch / tol}
    if instance["orthogonal"]:
        parts.update(
            step_against_its_definition(instance, step_theta, "gradient", instance["alpha"])
        )
    margin, parts = margin_parts(**parts)
    return Outcome(
        margin=margin,
        quantities={
            "n": instance["theta"].size,
            "cond_A": cond,
            "mismatch": mismatch,
            "relative_mismatch": mismatch / step if step > 0 else 0.0,
            "parts": parts,
        },
        tolerance=tol,
        tolerance_note="round-off of a backward-stable solve and two products",
    )


def _newton_mismatch(instance, h, h_numpy, h_inverse):
    f = log_sum_exp_objective(instance["M"], instance["c"], instance["Q"])
    theta = instance["theta"]
    step_theta = newton_step(f, theta)
    x = h_inverse(theta)
    fx = _composed(instance, h)
    step_x = newton_step(fx, x)
    mapped = h_numpy(step_x.x)
    mismatch = float(np.linalg.norm(mapped - step_theta.x))
    rel = mismatch / max(float(np.linalg.norm(step_theta.direction)), 1e-300)
    _, _, Hx = derivatives(fx, x)
    return rel, float(np.linalg.cond(Hx)), float(np.linalg.cond(step_theta.hessian)), step_theta


def newton_affine_margin(instance):
    r"""Newton's step commutes with :math:`\theta = Ax + b`: relative mismatch
    :math:`\|Ax^+ + b - \theta^+\|/\|\theta^+ - \theta\|`.

    Tolerance: the ``x``-space direction solves :math:`(A^\top HA)d = -A^\top\nabla f` with a
    backward-stable solve (relative error :math:`n u\,\mathrm{cond}(A^\top HA)`), the
    :math:`\theta`-space one :math:`Hd = -\nabla f` (:math:`n u\,\mathrm{cond}(H)`), and mapping
    and the derivatives of CasADi add :math:`n u\,\mathrm{cond}(A)` each:
    :math:`\tau = 10 n u (\mathrm{cond}(A^\top HA) + \mathrm{cond}(H) + \mathrm{cond}(A))`.
    Margin :math:`1 - \text{mismatch}/\tau`, and the parts of
    :func:`step_against_its_definition` (the :math:`\theta`-step against :math:`Hd =
    -\nabla f` and :math:`\theta + d`, derivatives from CasADi).
    """
    import casadi as ca

    A, b = instance["A"], instance["b"]
    rel, cond_x, cond_theta, step_theta = _newton_mismatch(
        instance,
        lambda X: ca.mtimes(ca.DM(A), X) + ca.DM(b),
        lambda x: A @ x + b,
        lambda t: np.linalg.solve(A, t - b),
    )
    n = b.size
    tol = 10 * n * U * (cond_x + cond_theta + np.linalg.cond(A))
    margin, parts = margin_parts(
        statement=1 - rel / tol, **step_against_its_definition(instance, step_theta, "newton")
    )
    return Outcome(
        margin=margin,
        quantities={
            "n": n,
            "cond_A": float(np.linalg.cond(A)),
            "cond_H_x": cond_x,
            "relative_mismatch": rel,
            "parts": parts,
        },
        tolerance=tol,
        tolerance_note="backward-stable solves: n u times the condition numbers",
    )


def sample_positive(rng, max_dim=6):
    instance = sample_objective(rng, max_dim=max_dim)
    instance["theta"] = np.exp(rng.normal(scale=0.5, size=instance["theta"].size))
    return instance


def newton_nonlinear_margin(instance):
    r"""Under :math:`\theta = \exp(x)` (elementwise) Newton's step does not commute: the
    ``x``-space Hessian gains :math:`\mathrm{diag}(\partial f/\partial\theta \odot \theta)`.
    Same measure and tolerance model as ``newton-step-affine-invariant``; the relative mismatch
    is of order one, far beyond :math:`\tau`. The ``x``-space step can be so long that
    :math:`e^{x^+}` overflows (one thorough trial in 1000): the mismatch is then unbounded, and
    the margin is the most negative finite number (``overflow`` reported), since a store keeps
    finite margins only."""
    import casadi as ca

    with np.errstate(over="ignore"):
        rel, cond_x, cond_theta, _ = _newton_mismatch(instance, ca.exp, np.exp, np.log)
    n = instance["theta"].size
    jac_cond = float(instance["theta"].max() / instance["theta"].min())
    tol = 10 * n * U * (cond_x + cond_theta + jac_cond)
    overflow = not np.isfinite(rel)
    return Outcome(
        margin=-np.finfo(float).max if overflow else 1 - rel / tol,
        quantities={
            "n": n,
            "relative_mismatch": None if overflow else rel,
            "cond_H_x": cond_x,
            "overflow": overflow,
        },
        tolerance=tol,
        tolerance_note="as for the affine case, with the Jacobian diag(theta)",
    )


def sample_steepest(rng, max_dim=6):
    n = int(rng.integers(2, max_dim + 1))
    logits = rng.normal(size=n)  # a categorical over n + 1 outcomes, last logit fixed at 0
    return {"g": rng.normal(size=n), "eps": float(10 ** rng.uniform(-4, -1)), "logits": logits}


def _agreement(reference, other, length, eps_length):
    cos = float(reference @ other / (np.linalg.norm(reference) * np.linalg.norm(other)))
    return min(
        1 - (1 - cos) / STEEPEST_TOL, 1 - abs(length - eps_length) / (STEEPEST_TOL * eps_length)
    ), cos


def _closed_form_length(length, eps):
    """The closed form's own length against the budget: an exact formula, so to round-off
    (a few ulps per operation of a norm and a triangular solve, 1e-12 relative)."""
    return 1 - abs(length - eps) / (1e-12 * eps)


def euclidean_margin(instance):
    r"""The closed form :math:`\varepsilon g/\|g\|` solves :math:`\max g^\top d` s.t.
    :math:`\|d\|_2 \le \varepsilon`: compared with the SOCP (CVXPY + Clarabel) and CasADi +
    IPOPT solutions, run at 1e-10 and 1e-12. Margin: the worst of
    :math:`1 - (1 - \cos)/10^{-8}` and :math:`1 - |\|d\| - \varepsilon|/(10^{-8}\varepsilon)`
    over the two solvers (two orders of magnitude above Clarabel's 1e-10), and of the closed
    form's own length :math:`1 - |\|d^*\| - \varepsilon|/(10^{-12}\varepsilon)` (the solvers'
    lengths alone would not see a closed form of the wrong length)."""
    g, eps = instance["g"], instance["eps"]
    closed = steepest_ascent(g, None, eps).direction
    margins, coss = [_closed_form_length(float(np.linalg.norm(closed)), eps)], []
    for backend in ("socp", "ipopt"):
        d = steepest_ascent(g, None, eps, backend=backend).direction
        m, cos = _agreement(closed, d, float(np.linalg.norm(d)), eps)
        margins.append(m)
        coss.append(cos)
    return Outcome(
        margin=min(margins),
        quantities={"n": g.size, "eps": eps, "cos_socp": coss[0], "cos_ipopt": coss[1]},
        tolerance=STEEPEST_TOL,
        tolerance_note="solver tolerances 1e-10 (Clarabel), 1e-12 (IPOPT), two orders of slack",
    )


def kl_steepest_margin(instance):
    r"""The natural gradient with its KL scale,
    :math:`d^* = \sqrt{2\varepsilon/(g^\top G^{-1}g)}\,G^{-1}g`, solves
    :math:`\max g^\top d` s.t. :math:`\tfrac12 d^\top Gd \le \varepsilon` for the Fisher matrix
    ``G`` of a categorical distribution; compared with the SOCP and IPOPT solutions (same
    margin as ``steepest-ascent-euclidean``, lengths measured in the metric). The closed form's
    own :math:`\tfrac12 d^{*\top}Gd^*` must equal :math:`\varepsilon` to the round-off of two
    triangular solves, :math:`10nu\,\mathrm{cond}(G)` relative."""
    g, eps = instance["g"], instance["eps"]
    logits = instance["logits"]
    G = Categorical(logits.size + 1).fisher(logits)
    closed = steepest_ascent(g, G, eps).direction
    # the closed form's KL length: 1/2 d^T G d, to round-off amplified by cond(G)
    half_dGd = float(0.5 * closed @ G @ closed)
    margins = [1 - abs(half_dGd - eps) / (10 * g.size * U * np.linalg.cond(G) * eps)]
    coss = []
    for backend in ("socp", "ipopt"):
        d = steepest_ascent(g, G, eps, backend=backend).direction
        m, cos = _agreement(closed, d, float(0.5 * d @ G @ d), eps)
        margins.append(m)
        coss.append(cos)
    return Outcome(
        margin=min(margins),
        quantities={
            "n": g.size,
            "eps": eps,
            "cond_G": float(np.linalg.cond(G)),
            "cos_socp": coss[0],
            "cos_ipopt": coss[1],
            "half_dGd": half_dGd,
        },
        tolerance=STEEPEST_TOL,
        tolerance_note="solver tolerances 1e-10 (Clarabel), 1e-12 (IPOPT), two orders of slack",
    )


_T = budgets(12, 100, 1000)
_S = budgets({"max_dim": 6}, {"max_dim": 12}, {"max_dim": 30})
SLIDES = "CS 287 Lecture 20 (slides 1-4); Boyd & Vandenberghe 2004, §9.5"
ERRATA_NEWTON = (
    "The slide writes (A^T H A)^{-1} A^T grad f = A^{-1} grad f, dropping H^{-1}: "
    "it is A^{-1} H^{-1} grad f; the Newton step is "
    "-H^{-1} grad f for maximization too."
)
ERRATA_GRADIENT = (
    "The slide says 'descent' but writes + alpha grad f (ascent), and "
    "'x^(k+1) = theta^(k+1)' means A x^(k+1) = theta^(k+1)."
)

CLAIMS = [
    Claim(
        id="gradient-step-affine-invariant",
        title="A gradient step does not commute with a general linear reparameterization",
        statement=r"\theta = Ax + b,\ A A^\top \ne I \not\Rightarrow Ax^+ + b = \theta^+",
        source=SLIDES,
        hypotheses="drops orthogonality of A (condition number 2 to 1e3)",
        expect="fails",
        sample=sample_objective,
        evaluate=gradient_mismatch_margin,
        trials=_T,
        sizes=_S,
        errata=ERRATA_GRADIENT,
        margin_units="1 - mismatch / round-off bound",
    ),
    Claim(
        id="gradient-step-orthogonal-invariant",
        title="A gradient step commutes with a rotation",
        statement=r"\theta = Qx + b,\ Q^\top Q = I \Rightarrow Qx^+ + b = \theta^+",
        source=SLIDES,
        hypotheses="Q orthogonal",
        expect="holds",
        sample=lambda rng, **size: sample_objective(rng, orthogonal=True, **size),
        evaluate=gradient_mismatch_margin,
        trials=_T,
        sizes=_S,
        errata=ERRATA_GRADIENT,
        margin_units="1 - mismatch / round-off bound",
    ),
    Claim(
        id="newton-step-affine-invariant",
        title="Newton's step commutes with an affine reparameterization",
        statement=r"\theta = Ax + b \Rightarrow Ax^+ + b = \theta^+ \text{ (Newton)}",
        source=SLIDES,
        hypotheses="f twice differentiable with invertible Hessian at theta; A invertible",
        expect="holds",
        sample=sample_objective,
        evaluate=newton_affine_margin,
        trials=_T,
        sizes=_S,
        errata=ERRATA_NEWTON,
        margin_units="1 - relative mismatch / (10 n u (condition numbers))",
    ),
    Claim(
        id="newton-step-nonlinear-invariant",
        title="Newton's step does not commute with a nonlinear reparameterization",
        statement=r"\theta = e^{x} \not\Rightarrow e^{x^+} = \theta^+ \text{ (Newton)}",
        source=SLIDES + "",
        hypotheses="drops affinity: theta = exp(x) elementwise",
        expect="fails",
        sample=sample_positive,
        evaluate=newton_nonlinear_margin,
        trials=_T,
        sizes=_S,
        margin_units="1 - relative mismatch / round-off bound",
    ),
    Claim(
        id="steepest-ascent-euclidean",
        title="The normalized gradient is the steepest-ascent direction in a Euclidean ball",
        statement=r"\arg\max_{\|d\|_2 \le \varepsilon} g^\top d = \varepsilon g / \|g\|",
        source="CS 287 Lecture 20; Boyd & Vandenberghe 2004, §9.4",
        hypotheses="g != 0, eps > 0",
        expect="holds",
        sample=sample_steepest,
        evaluate=euclidean_margin,
        trials=_T,
        sizes=_S,
        margin_units="min of 1 - (1 - cos)/1e-8 and 1 - length error/(1e-8 eps)",
    ),
    Claim(
        id="natural-gradient-kl-steepest",
        title="The natural gradient is the steepest-ascent direction under a KL budget",
        statement=r"\arg\max_{\frac12 d^\top G d \le \varepsilon} g^\top d = "
        r"\sqrt{\tfrac{2\varepsilon}{g^\top G^{-1} g}}\, G^{-1} g",
        source="Amari 1998, Neural Computation 10(2), Thm 1; CS 287 Lecture 20",
        hypotheses="G positive definite (the Fisher matrix of a categorical), eps > 0",
        expect="holds",
        sample=sample_steepest,
        evaluate=kl_steepest_margin,
        trials=_T,
        sizes=_S,
        errata="The lecture's '= G^{-1} grad f' gives the direction only; the maximizer has the "
        "scale sqrt(2 eps / g^T G^{-1} g).",
        margin_units="min of 1 - (1 - cos)/1e-8 and 1 - length error/(1e-8 eps)",
    ),
]
