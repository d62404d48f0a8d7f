r"""Finite partially observable MDPs: the model, the belief update, named instances.

A finite POMDP is a :class:`~theory.mdp.FiniteMDP` (states :math:`s`, actions :math:`a`,
transitions :math:`T(s' \mid s, a)`, rewards :math:`R(s, a)`, discount :math:`\gamma`) whose
state is hidden: after action :math:`a` leads to :math:`s'`, the agent sees an observation
:math:`o \in \{0, \dots, Z-1\}` with probability :math:`O(o \mid s', a)`. Every action is
available in every state (the agent does not know the state it is in).

Storage
-------
``O`` is a ``scipy.sparse`` CSR array of shape ``(S*A, Z)`` whose row ``s'*A + a`` is
:math:`O(\cdot \mid s', a)`: the same pair layout as the MDP's ``P``.

Belief update
-------------
A belief :math:`b` is a distribution over the hidden state. After action :math:`a` and
observation :math:`o` (Bayes' rule, Smallwood & Sondik 1973; Kaelbling, Littman & Cassandra
1998):

.. math::

    b'(s') = \frac{O(o \mid s', a) \sum_s T(s' \mid s, a)\, b(s)}{P(o \mid b, a)}, \qquad
    P(o \mid b, a) = \sum_{s'} O(o \mid s', a) \sum_s T(s' \mid s, a)\, b(s).

:meth:`FinitePOMDP.update` applies it to a batch of beliefs (an ``(n, S)`` array: one sparse
product per call) and returns the normaliser too; an observation of probability 0 under a
belief is an error, never a NaN belief. The belief is a sufficient statistic of the history,
and the beliefs form the state space of the *belief MDP*, whose finite-horizon value functions
are piecewise linear and convex (Smallwood & Sondik 1973): :mod:`solvers.pomdp`.

Named instances
---------------
:func:`tiger`: two states (the tiger behind the left or the right door), actions *listen*,
*open-left*, *open-right*, observations *hear-left*, *hear-right*. Listening costs 1, leaves
the state unchanged and hears the tiger's side with probability 0.85; opening the tiger's door
costs 100, the other door earns 10, and either opening resets the tiger to a uniformly random
side with an uninformative observation. (Cassandra, Kaelbling & Littman 1994; the numbers were
checked against three public encodings of the model, pomdp.org's ``tiger.aaai.POMDP`` among
them, not against the paper's text.) :func:`random_pomdp`: random sparse transitions and
dense random observation rows. :func:`fully_observable`: an MDP with ``O`` the identity, whose
belief MDP is the MDP itself on the simplex's vertices.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.sparse as sp

from theory.errors import InvalidArgumentError, InvalidModelError
from theory.mdp import DEFAULT_ATOL, FiniteMDP, check_mdp
from theory.validation import (
    check_probability_entries,
    check_rng,
    check_tolerance,
    integer,
    real_array,
)

__all__ = [
    "BeliefUpdate",
    "FinitePOMDP",
    "check_pomdp",
    "fully_observable",
    "random_pomdp",
    "tiger",
]

BELIEF_ATOL = 1e-9


@dataclass(frozen=True)
class BeliefUpdate:
    """Posterior beliefs ``(n, S)`` and the probability ``P(o | b, a)`` of each observation
    ``(n,)``."""

    beliefs: np.ndarray
    probability: np.ndarray


def _as_observations(O, n_rows, name="O"):
    if sp.issparse(O):
        out = sp.csr_array(O, dtype=np.float64)
    else:
        dense = real_array(O, name, InvalidModelError)
        if dense.ndim != 2:
            raise InvalidModelError(f"{name} must be 2-D (S*A, Z), got shape {dense.shape}")
        out = sp.csr_array(dense)
    out.sum_duplicates()
    out.sort_indices()
    if out.shape[0] != n_rows:
        raise InvalidModelError(
            f"{name} has {out.shape[0]} rows, expected S*A = {n_rows} (row s'*A + a holds "
            "O(. | s', a))"
        )
    return out


class FinitePOMDP:
    """A finite POMDP: a fully available :class:`~theory.mdp.FiniteMDP` and observation
    probabilities (module docstring).

    Parameters
    ----------
    mdp : FiniteMDP
        The hidden dynamics and rewards; every action available in every state.
    O : sparse matrix or array_like, shape (S*A, Z)
        Row ``s'*A + a`` holds ``O(. | s', a)``.
    initial : array_like (S,), optional
        The initial belief (uniform by default).
    names : dict, optional
        ``{"states": [...], "actions": [...], "observations": [...]}`` for messages and
        reports.
    atol : float
        Tolerance on the row sums of ``O`` and of ``initial``.

    Raises
    ------
    InvalidModelError
        Naming the argument, the index and the value.

    Examples
    --------
    >>> pomdp = tiger()
    >>> pomdp.n_states, pomdp.n_actions, pomdp.n_observations
    (2, 3, 2)
    >>> pomdp.update([0.5, 0.5], action=0, observation=0).beliefs.round(2).tolist()
    [[0.85, 0.15]]
    """

    def __init__(self, mdp, O, *, initial=None, names=None, atol=DEFAULT_ATOL):
        check_mdp(mdp, "mdp")
        atol = check_tolerance(atol, "atol", InvalidModelError)
        if not mdp.all_available:
            s, a = np.argwhere(~mdp.available)[0]
            raise InvalidModelError(
                f"mdp has action a={a} unavailable in state s={s}: a POMDP needs every action "
                "available in every state (the agent does not know its state)"
            )
        self.mdp = mdp
        S, A = mdp.n_states, mdp.n_actions
        O = _as_observations(O, S * A)
        if O.shape[1] == 0:
            raise InvalidModelError("O has 0 columns: the POMDP needs at least one observation")
        self.O = O
        self._validate_observations(atol)
        if initial is None:
            self.initial = np.full(S, 1.0 / S)
        else:
            self.initial = self._check_distribution(initial, "initial", atol, InvalidModelError)
        self.names = self._check_names(names)

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_dense(cls, T, R, O, gamma, *, initial=None, names=None, atol=DEFAULT_ATOL):
        """Build a POMDP from dense arrays ``T[a, s, s']``, ``R`` (any form
        :meth:`FiniteMDP.from_dense` takes) and ``O[a, s', o]``."""
        mdp = FiniteMDP.from_dense(T, R, gamma, atol=atol)
        O = real_array(O, "O", InvalidModelError)
        S, A = mdp.n_states, mdp.n_actions
        if O.ndim != 3 or O.shape[:2] != (A, S):
            raise InvalidModelError(
                f"O must have shape (A, S, Z) = ({A}, {S}, Z) (O[a, s', o]), got {O.shape}"
            )
        return cls(
            mdp,
            O.transpose(1, 0, 2).reshape(S * A, O.shape[2]),
            initial=initial,
            names=names,
            atol=atol,
        )

    @classmethod
    def from_pomdp_file(cls, path, *, atol=1e-6):
        """Read a POMDP in Cassandra's file format (the ``.POMDP`` files of pomdp-solve,
        SARSOP, POMDPs.jl): :func:`theory.pomdp_file.read_pomdp_file`. ``atol`` is the
        tolerance on the row sums (files print rounded probabilities)."""
        from theory.pomdp_file import read_pomdp_file

        return read_pomdp_file(path, atol=atol)

    def to_pomdp_file(self, path):
        """Write this POMDP in Cassandra's file format (exact numbers, expected rewards):
        :func:`theory.pomdp_file.write_pomdp_file`."""
        from theory.pomdp_file import write_pomdp_file

        write_pomdp_file(self, path)

    @classmethod
    def from_spec(cls, spec):
        """Build a POMDP from a small declarative form, with names.

        ``spec`` is a dict with ``states``, ``actions``, ``observations`` (lists of names),
        ``discount``, ``transitions`` and ``observation_probabilities`` (per action name:
        ``"identity"``, ``"uniform"`` or a matrix — rows ``s`` resp. ``s'``), ``rewards`` (per
        action name: a number, or a per-state mapping or list) and optionally ``initial``
        (``"uniform"``, a list, or a mapping of state names to probabilities).

        Examples
        --------
        >>> spec = {
        ...     "states": ["left", "right"], "actions": ["stay"], "observations": ["ping"],
        ...     "discount": 0.9, "transitions": {"stay": "identity"},
        ...     "observation_probabilities": {"stay": "uniform"}, "rewards": {"stay": 1.0},
        ... }
        >>> FinitePOMDP.from_spec(spec).n_observations
        1
        """
        if not isinstance(spec, dict):
            raise InvalidModelError(f"spec must be a dict, got {type(spec).__name__}")
        known = {
            "states",
            "actions",
            "observations",
            "discount",
            "transitions",
            "observation_probabilities",
            "rewards",
            "initial",
        }
        unknown = sorted(set(spec) - known)
        if unknown:
            raise InvalidModelError(f"spec has unknown keys {unknown}; known: {sorted(known)}")
        missing = sorted(known - {"initial"} - set(spec))
        if missing:
            raise InvalidModelError(f"spec is missing {missing}")
        states, actions, observations = (
            _names(spec[key], f"spec[{key!r}]") for key in ("states", "actions", "observations")
        )
        S, Z = len(states), len(observations)

        def per_action(key):
            table = spec[key]
            if not isinstance(table, dict) or set(table) != set(actions):
                got = sorted(table) if isinstance(table, dict) else type(table).__name__
                raise InvalidModelError(
                    f"spec[{key!r}] must map every action {actions} to a value, got {got}"
                )
            return table

        def matrix(value, rows, cols, where):
            if isinstance(value, str):
                if value == "identity" and rows == cols:
                    return np.eye(rows)
                if value == "uniform":
                    return np.full((rows, cols), 1.0 / cols)
                raise InvalidModelError(
                    f"{where} = {value!r}; expected 'identity' (square only), 'uniform' or a "
                    f"({rows}, {cols}) matrix"
                )
            M = real_array(value, where, InvalidModelError)
            if M.shape != (rows, cols):
                raise InvalidModelError(f"{where} must have shape ({rows}, {cols}), got {M.shape}")
            return M

        def rewards(value, where):
            if isinstance(value, dict):
                if set(value) != set(states):
                    raise InvalidModelError(
                        f"{where} must give a reward for every state {states}, got {sorted(value)}"
                    )
                value = [value[s] for s in states]
            r = real_array(value, where, InvalidModelError)
            if r.ndim == 0:
                return np.full(S, float(r))
            if r.shape != (S,):
                raise InvalidModelError(f"{where} must be a number or have {S} entries")
            return r

        transitions = per_action("transitions")
        obs = per_action("observation_probabilities")
        rew = per_action("rewards")
        T = np.stack([matrix(transitions[a], S, S, f"spec['transitions'][{a!r}]") for a in actions])
        O = np.stack(
            [matrix(obs[a], S, Z, f"spec['observation_probabilities'][{a!r}]") for a in actions]
        )
        R = np.stack([rewards(rew[a], f"spec['rewards'][{a!r}]") for a in actions], axis=1)
        initial = spec.get("initial", "uniform")
        if isinstance(initial, str):
            if initial != "uniform":
                raise InvalidModelError(f"spec['initial'] = {initial!r}; expected 'uniform'")
            initial = None
        elif isinstance(initial, dict):
            if not set(initial) <= set(states):
                raise InvalidModelError(
                    f"spec['initial'] names unknown states {sorted(set(initial) - set(states))}"
                )
            initial = [float(initial.get(s, 0.0)) for s in states]
        names = {"states": states, "actions": actions, "observations": observations}
        return cls.from_dense(T, R, O, spec["discount"], initial=initial, names=names)

    # ------------------------------------------------------------------ validation
    def _validate_observations(self, atol):
        O, A = self.O, self.n_actions

        def pair(row):
            return f"s'={row // A}, a={row % A}"

        check_probability_entries(O, "O", pair, "o", "observation probabilities", InvalidModelError)
        sums = O.sum(axis=1)
        dev = np.abs(sums - 1.0)
        if dev.max() > atol:
            row = int(np.argmax(dev))
            raise InvalidModelError(
                f"O[{pair(row)}] sums to {sums[row]:.12g}, expected 1 within atol={atol:g}"
            )

    def _check_distribution(self, b, name, atol, error=InvalidArgumentError):
        b = real_array(b, name, error)
        S = self.n_states
        if b.shape != (S,):
            raise error(f"{name} must have shape ({S},), got {b.shape}")
        bad = ~np.isfinite(b) | (b < 0)
        if bad.any():
            i = int(np.argmax(bad))
            raise error(f"{name}[{i}] = {b[i]} is not a probability")
        if abs(b.sum() - 1.0) > atol:
            raise error(f"{name} sums to {b.sum():.12g}, expected 1 within atol={atol:g}")
        return b

    def _check_names(self, names):
        sizes = {
            "states": self.n_states,
            "actions": self.n_actions,
            "observations": self.n_observations,
        }
        if names is None:
            return {key: tuple(str(i) for i in range(n)) for key, n in sizes.items()}
        if not isinstance(names, dict) or not set(names) <= set(sizes):
            raise InvalidModelError(
                f"names must be a dict with keys among {sorted(sizes)}, got {names!r}"
            )
        out = {}
        for key, n in sizes.items():
            given = tuple(names.get(key, [str(i) for i in range(n)]))
            if len(given) != n:
                raise InvalidModelError(f"names[{key!r}] has {len(given)} entries, expected {n}")
            out[key] = tuple(str(x) for x in given)
        return out

    def check_beliefs(self, beliefs, name="beliefs", atol=BELIEF_ATOL):
        """``beliefs`` as an ``(n, S)`` float array of distributions (a single belief becomes
        one row), or :class:`~theory.errors.InvalidArgumentError` naming the row."""
        B = real_array(beliefs, name, copy=False)  # read only
        if B.ndim == 1:
            B = B[None, :]
        S = self.n_states
        if B.ndim != 2 or B.shape[1] != S:
            raise InvalidArgumentError(
                f"{name} must have shape (S,) or (n, S) with S={S}, got {B.shape}"
            )
        if B.shape[0] == 0:
            raise InvalidArgumentError(f"{name} must hold at least one belief, got none")
        bad = ~np.isfinite(B) | (B < 0)
        if bad.any():
            i, s = np.argwhere(bad)[0]
            raise InvalidArgumentError(f"{name}[{i}, {s}] = {B[i, s]} is not a probability")
        dev = np.abs(B.sum(axis=1) - 1.0)
        if dev.size and dev.max() > atol:
            i = int(np.argmax(dev))
            raise InvalidArgumentError(
                f"{name}[{i}] sums to {B[i].sum():.12g}, expected 1 within atol={atol:g}"
            )
        return B

    # ------------------------------------------------------------------ properties
    @property
    def n_states(self):
        return self.mdp.n_states

    @property
    def n_actions(self):
        return self.mdp.n_actions

    @property
    def n_observations(self):
        return self.O.shape[1]

    @property
    def gamma(self):
        return self.mdp.gamma

    @property
    def R(self):
        return self.mdp.R

    def __repr__(self):
        return (
            f"FinitePOMDP(n_states={self.n_states}, n_actions={self.n_actions}, "
            f"n_observations={self.n_observations}, gamma={self.gamma})"
        )

    @cached_property
    def _transitions(self):
        A = self.n_actions
        return tuple(sp.csr_array(self.mdp.P[a::A]) for a in range(A))

    @cached_property
    def _observations(self):
        A = self.n_actions
        return tuple(self.O[a::A].toarray() for a in range(A))

    def transition(self, action):
        """``T(s' | s, action)`` as a CSR ``(S, S)`` array (rows ``s``)."""
        return self._transitions[self._action(action)]

    def observation(self, action):
        """``O(o | s', action)`` as a dense ``(S, Z)`` array (rows ``s'``)."""
        return self._observations[self._action(action)]

    def _action(self, action):
        a = integer(action, "action", minimum=0)
        if a >= self.n_actions:
            raise InvalidArgumentError(f"action must be in [0, {self.n_actions}), got {action!r}")
        return a

    # ------------------------------------------------------------------ beliefs
    def predict(self, beliefs, action, *, validate=True):
        """``sum_s T(s' | s, a) b(s)`` for each row of ``beliefs`` (the state after ``a``,
        before the observation)."""
        B = self.check_beliefs(beliefs) if validate else beliefs
        a = self._action(action)
        return np.asarray(self._transitions[a].T @ B.T).T

    def observation_probabilities(self, beliefs, action, *, validate=True):
        """``P(o | b, a)`` as an ``(n, Z)`` array."""
        a = self._action(action)
        return self.predict(beliefs, a, validate=validate) @ self._observations[a]

    def update(self, beliefs, action, observation, *, validate=True):
        """The belief update (module docstring) of a batch of beliefs.

        Parameters
        ----------
        beliefs : array_like (S,) or (n, S)
        action : int
        observation : int or array_like of int (n,)
            One observation for all beliefs, or one per belief.

        Returns
        -------
        BeliefUpdate
            ``beliefs`` ``(n, S)`` and ``probability`` ``(n,)``.

        Raises
        ------
        InvalidArgumentError
            If an observation has probability 0 under its belief (the posterior is undefined).
        """
        B = self.check_beliefs(beliefs) if validate else beliefs
        a = self._action(action)
        Z = self.n_observations
        obs = np.asarray(observation)
        if obs.ndim == 0:
            o = integer(observation, "observation", minimum=0)
            if o >= Z:
                raise InvalidArgumentError(f"observation must be in [0, {Z}), got {observation!r}")
            likelihood = self._observations[a][:, o][None, :]
        else:
            if obs.shape != (B.shape[0],) or not np.issubdtype(obs.dtype, np.integer):
                raise InvalidArgumentError(
                    f"observation must be an int or {B.shape[0]} ints (one per belief), got "
                    f"dtype {obs.dtype} and shape {obs.shape}"
                )
            if obs.size and (obs.min() < 0 or obs.max() >= Z):
                i = int(np.argmax((obs < 0) | (obs >= Z)))
                raise InvalidArgumentError(f"observation[{i}] = {obs[i]} is not in [0, {Z})")
            likelihood = self._observations[a][:, obs].T
        joint = self.predict(B, a, validate=False)
        joint *= likelihood
        probability = joint.sum(axis=1)
        zero = probability <= 0
        if zero.any():
            i = int(np.argmax(zero))
            o = int(obs) if obs.ndim == 0 else int(obs[i])
            raise InvalidArgumentError(
                f"observation {o} ({self.names['observations'][o]}) has probability 0 under "
                f"beliefs[{i}] after action {a} ({self.names['actions'][a]}): the posterior is "
                "undefined"
            )
        joint /= probability[:, None]
        return BeliefUpdate(joint, probability)


def _names(value, where):
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        raise InvalidModelError(f"{where} must be a list of names, got {value!r}")
    names = [str(v) for v in value]
    if not names:
        raise InvalidModelError(f"{where} is empty")
    if len(set(names)) != len(names):
        raise InvalidModelError(f"{where} has repeated names: {names}")
    return names


def check_pomdp(pomdp, name="pomdp"):
    if not isinstance(pomdp, FinitePOMDP):
        raise InvalidArgumentError(f"{name} must be a FinitePOMDP, got {type(pomdp).__name__}")
    return pomdp


# ---------------------------------------------------------------------- named instances
def tiger(gamma=0.95, *, accuracy=0.85, listen=-1.0, treasure=10.0, tiger_door=-100.0):
    """The Tiger problem (module docstring): states tiger-left, tiger-right; actions listen,
    open-left, open-right; observations hear-left, hear-right."""
    accuracy = float(accuracy)
    if not 0.0 <= accuracy <= 1.0:
        raise InvalidArgumentError(f"accuracy must be in [0, 1], got {accuracy!r}")
    return FinitePOMDP.from_spec(
        {
            "states": ["tiger-left", "tiger-right"],
            "actions": ["listen", "open-left", "open-right"],
            "observations": ["hear-left", "hear-right"],
            "discount": gamma,
            "transitions": {"listen": "identity", "open-left": "uniform", "open-right": "uniform"},
            "observation_probabilities": {
                "listen": [[accuracy, 1 - accuracy], [1 - accuracy, accuracy]],
                "open-left": "uniform",
                "open-right": "uniform",
            },
            "rewards": {
                "listen": listen,
                "open-left": {"tiger-left": tiger_door, "tiger-right": treasure},
                "open-right": {"tiger-left": treasure, "tiger-right": tiger_door},
            },
        }
    )


def random_pomdp(rng, n_states, n_actions, n_observations, *, n_successors=None, gamma=0.95):
    """A random POMDP: the transitions and rewards of :func:`theory.examples.random_mdp`, and
    observation rows uniform on (0, 1], normalized (every observation possible everywhere)."""
    from theory.examples import random_mdp

    rng = check_rng(rng)
    Z = integer(n_observations, "n_observations")
    mdp = random_mdp(rng, n_states, n_actions, n_successors=n_successors, gamma=gamma)
    O = 1.0 - rng.random((mdp.n_states * mdp.n_actions, Z))
    return FinitePOMDP(mdp, O / O.sum(axis=1, keepdims=True))


def fully_observable(mdp):
    """``mdp`` with ``O(o | s', a) = [o = s']``: the belief stays on the simplex's vertices."""
    check_mdp(mdp, "mdp")
    S, A = mdp.n_states, mdp.n_actions
    rows = np.arange(S * A)
    O = sp.csr_array((np.ones(S * A), (rows, rows // A)), shape=(S * A, S))
    return FinitePOMDP(mdp, O)
