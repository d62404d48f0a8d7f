"""Teeth of the step claims: a step that depends on the coordinates, a Newton step that is a
gradient step or uses only the Hessian's diagonal, and steepest-ascent closed forms of the
wrong length."""

from dataclasses import replace

import numpy as np
import pytest

import checks.claims.steps as steps_claims
import solvers.steps
from solvers.steps import StepResult, derivatives


def test_gradient_step_normalized_in_the_one_norm(monkeypatch, caught):
    def gradient_step(objective, x, *, step_size=1.0, **kwargs):
        f, g, _ = derivatives(objective, x, hessian=False)
        d = step_size * g / np.abs(g).sum()
        return StepResult(np.asarray(x, dtype=float) + d, d, f, g)

    monkeypatch.setattr(steps_claims, "gradient_step", gradient_step)
    caught("gradient-step-orthogonal-invariant")


@pytest.mark.parametrize("bug", ["gradient", "diagonal"])
def test_newton_step_that_is_not_newton(monkeypatch, caught, bug):
    def newton_step(objective, x, *, step_size=1.0, **kwargs):
        f, g, H = derivatives(objective, x)
        d = g if bug == "gradient" else -g / np.diag(H)
        return StepResult(np.asarray(x, dtype=float) + step_size * d, step_size * d, f, g, H)

    monkeypatch.setattr(steps_claims, "newton_step", newton_step)
    caught("newton-step-affine-invariant")


def test_euclidean_closed_form_scaled_by_the_one_norm(monkeypatch, caught):
    original = solvers.steps.steepest_ascent

    def steepest_ascent(g, metric=None, eps=1e-2, *, backend="closed-form", **kwargs):
        found = original(g, metric, eps, backend=backend, **kwargs)
        if backend == "closed-form" and metric is None:
            return replace(found, direction=eps * np.asarray(g) / np.abs(g).sum())
        return found

    monkeypatch.setattr(steps_claims, "steepest_ascent", steepest_ascent)
    caught("steepest-ascent-euclidean")


def test_natural_gradient_closed_form_without_the_two(monkeypatch, caught):
    # sqrt(eps / g^T G^-1 g) instead of sqrt(2 eps / g^T G^-1 g)
    original = solvers.steps.steepest_ascent

    def steepest_ascent(g, metric=None, eps=1e-2, *, backend="closed-form", **kwargs):
        found = original(g, metric, eps, backend=backend, **kwargs)
        if backend == "closed-form" and metric is not None:
            return replace(found, direction=found.direction / np.sqrt(2))
        return found

    monkeypatch.setattr(steps_claims, "steepest_ascent", steepest_ascent)
    caught("natural-gradient-kl-steepest")


@pytest.mark.parametrize(
    ("old", "new"),
    [
        ("d = step_size * g", "d = g"),  # the step size lost
        ("StepResult(_point(x) + d, d,", "StepResult(_point(x) - d, d,"),  # a descent point
    ],
    ids=["without-the-step-size", "point-stepped-downhill"],
)
def test_gradient_step_with_a_bug_both_coordinate_systems_share(
    monkeypatch, caught, rewritten, old, new
):
    """A bug in the step itself, so in both coordinate systems: the rotated steps still agree,
    and only the step's own definition sees it."""
    monkeypatch.setattr(
        steps_claims, "gradient_step", rewritten(solvers.steps, "gradient_step", old, new)
    )
    caught("gradient-step-orthogonal-invariant")


def test_newton_step_uphill_in_both_coordinate_systems(monkeypatch, caught, rewritten):
    """H^{-1} grad f added instead of subtracted, in both coordinate systems: affine
    invariance still holds; the step's residual H d + grad f does not vanish."""
    monkeypatch.setattr(
        steps_claims,
        "newton_step",
        rewritten(
            solvers.steps,
            "newton_step",
            'd = -step_size * sla.solve(H, g, assume_a="sym")',
            'd = step_size * sla.solve(H, g, assume_a="sym")',
        ),
    )
    caught("newton-step-affine-invariant")
