"""Teeth of the options claims: an option model whose stopping distribution forgets the
discount, hallway options that stop after one step, option learners whose options stop after
every step or whose intra-option target forgets the termination or the discount, an
intra-option operator that switches to options that may not start, an intra-option
solve whose certificate has lost its unit round-off, SMDP value iteration stopping early with a
certificate that says so, and its bound after a fixed number of sweeps too small."""

import dataclasses

import numpy as np

import checks.claims.options as options_claims
import solvers._compiled
import solvers.options


def test_option_model_without_the_discount(monkeypatch, caught):
    original = solvers.options.option_model

    def option_model(mdp, option):
        model = original(mdp, option)
        if option.primitive_action is not None:
            return model
        return dataclasses.replace(model, transition=model.transition / mdp.gamma)

    monkeypatch.setattr(solvers.options, "option_model", option_model)
    caught("options-with-primitives-recover-optimal-value")


def test_hallway_options_that_stop_after_one_step(monkeypatch, caught):
    original = options_claims.hallway_options

    def hallway_options(domain):
        return [
            dataclasses.replace(o, termination=np.ones_like(o.termination))
            for o in original(domain)
        ]

    monkeypatch.setattr(options_claims, "hallway_options", hallway_options)
    caught("hallway-options-plan-in-two-iterations")


def test_option_model_stopping_without_the_discount_against_simulation(monkeypatch, caught):
    original = solvers.options.option_model

    def option_model(mdp, option):
        model = original(mdp, option)
        return dataclasses.replace(model, transition=model.transition / mdp.gamma)

    monkeypatch.setattr(solvers.options, "option_model", option_model)
    caught("option-model-matches-simulation")


def test_smdp_learner_whose_options_stop_after_every_step(monkeypatch, caught):
    """Options executed one step at a time (the loop confusing an option with its first
    action): A + H is then A with duplicated actions, and not faster."""
    original = solvers.options._OptionWorld.__init__

    def init(self, *args, **kwargs):
        original(self, *args, **kwargs)
        self.beta = [[1.0] * len(b) for b in self.beta]

    monkeypatch.setattr(solvers.options._OptionWorld, "__init__", init)
    caught("smdp-q-learning-faster-with-options")


def _intra_target_rewritten(monkeypatch, rewritten_module, new):
    """The learner's target replaced (in the compiled loop and in the expected update the
    claim builds from it)."""
    kernel = rewritten_module(
        solvers._compiled,
        "return reward + gamma * ((1 - beta_next) * same_next + beta_next * best_next)",
        new,
    )
    monkeypatch.setattr(solvers.options, "_compiled", kernel)


def test_intra_option_target_that_never_continues_the_option(monkeypatch, caught, rewritten_module):
    """The target bootstraps from the best option even where the option goes on (U ignores
    beta): the learner converges to another fixed point and its error stalls."""
    _intra_target_rewritten(monkeypatch, rewritten_module, "return reward + gamma * best_next")
    caught("intra-option-learning-converges")


def test_intra_option_target_without_the_discount(monkeypatch, caught, rewritten_module):
    _intra_target_rewritten(
        monkeypatch,
        rewritten_module,
        "return reward + (1 - beta_next) * same_next + beta_next * best_next",
    )
    caught("intra-option-learning-converges")


def test_intra_option_operator_switching_to_options_that_may_not_start(monkeypatch, caught):
    """The exact part: the operator's switch takes the best of every option, ignoring the
    initiation sets; its fixed point is no longer the SMDP option values."""
    original = solvers.options._best_startable

    def best_startable(Q, startable):
        return original(Q, np.ones_like(startable))

    monkeypatch.setattr(solvers.options, "_best_startable", best_startable)
    caught("intra-option-learning-converges")


def test_intra_option_certificate_without_the_unit_roundoff(monkeypatch, caught, rewritten):
    """The round-off term of the intra-option solve's bound without its u: a certificate of
    about the values' size, which once widened the exact part's tolerance and held."""
    solve = rewritten(
        solvers.options,
        "intra_option_value_iteration",
        "roundoff = (width + 4) * u * float",
        "roundoff = (width + 4) * float",
    )
    monkeypatch.setattr(options_claims, "intra_option_value_iteration", solve)
    caught("intra-option-learning-converges")


def test_smdp_value_iteration_stopping_early_with_a_consistent_certificate(
    monkeypatch, caught, rewritten
):
    """The stopping threshold without its factor 1 - modulus: the solve stops early and its
    certificate says so; a tolerance read from that certificate would have widened with it."""
    monkeypatch.setattr(
        options_claims,
        "smdp_value_iteration",
        rewritten(
            solvers.options,
            "smdp_value_iteration",
            "threshold = tol * (1 - modulus) / max(modulus, 1e-300)",
            "threshold = tol / max(modulus, 1e-300)",
        ),
    )
    caught("options-with-primitives-recover-optimal-value")


def test_smdp_sweeps_bound_over_one_plus_the_modulus(monkeypatch, caught, rewritten):
    """The bound after a fixed number of sweeps with 1 + m for 1 - m: too small to cover V_2's
    distance to the fixed point."""
    monkeypatch.setattr(
        options_claims,
        "smdp_value_iteration",
        rewritten(
            solvers.options,
            "smdp_value_iteration",
            "bound = residual * modulus / (1 - modulus) if sweeps",
            "bound = residual * modulus / (1 + modulus) if sweeps",
        ),
    )
    caught("hallway-options-plan-in-two-iterations")


def test_smdp_sweeps_residual_with_the_wrong_sign(monkeypatch, caught, rewritten):
    """SMDP value iteration's fixed sweeps measuring |V_new + V|: the bound after two sweeps
    is then far too loose, which a bound check passes."""
    import checks.claims.options as option_claims
    import solvers.options

    wrong = rewritten(
        solvers.options,
        "smdp_value_iteration",
        """            residual = float(np.abs(new - V).max())
            V = new
            history.append(V.copy())""",
        """            residual = float(np.abs(new + V).max())
            V = new
            history.append(V.copy())""",
    )
    monkeypatch.setattr(option_claims, "smdp_value_iteration", wrong)
    caught("hallway-options-plan-in-two-iterations")
