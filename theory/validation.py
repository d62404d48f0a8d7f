"""Argument validation shared by the package: every message names the argument and echoes the
offending value, and no raw numpy error reaches the user."""

from __future__ import annotations

import numbers

import numpy as np

from theory.errors import InvalidArgumentError

__all__ = [
    "check_rng",
    "check_probability_entries",
    "check_state_vector",
    "check_tolerance",
    "integer",
    "real_array",
    "real_number",
    "state_weights",
]


def _shown(value, limit=60):
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def real_array(x, name, error=InvalidArgumentError, *, ndim=None, copy=True):
    """``x`` as a float64 array, or ``error`` naming ``name``: complex values (never silently
    dropped to their real part), strings, ragged nestings and objects are refused. With
    ``copy=False`` a float64 array comes back as itself (for callers that only read it)."""
    try:
        array = np.asarray(x)
    except ValueError as exc:  # ragged nesting, in numpy >= 1.24
        raise error(
            f"{name} must be a rectangular array of real numbers, got {_shown(x)} ({exc})"
        ) from None
    if np.iscomplexobj(array):
        raise error(f"{name} must be real-valued, got complex values such as {_shown(x)}")
    if array.dtype == object or not (
        np.issubdtype(array.dtype, np.number) or array.dtype == np.bool_
    ):
        raise error(
            f"{name} must be an array of real numbers, got {_shown(x)} (dtype {array.dtype})"
        )
    array = array.astype(np.float64, copy=copy)
    if ndim is not None and array.ndim != ndim:
        raise error(f"{name} must be {ndim}-D, got shape {array.shape}")
    return array


def real_number(x, name, error=InvalidArgumentError):
    """``x`` as a float if it is a real number (a Python or numpy real, not a bool or a
    string), else ``error`` naming ``name``."""
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, numbers.Real):
        raise error(f"{name} must be a real number, got {_shown(x)} ({type(x).__name__})")
    return float(x)


def positive_number(x, name, error=InvalidArgumentError):
    """A finite number ``> 0`` (a step size, an accuracy, a difference step)."""
    value = real_number(x, name, error)
    if not (np.isfinite(value) and value > 0):
        raise error(f"{name} must be a finite number > 0, got {_shown(x)}")
    return value


def check_tolerance(x, name, error=InvalidArgumentError):
    """A finite, non-negative tolerance (a NaN would disable every comparison with it)."""
    value = real_number(x, name, error)
    if not (np.isfinite(value) and value >= 0):
        raise error(f"{name} must be a finite number >= 0, got {_shown(x)}")
    return value


def integer(x, name, *, minimum=1, error=InvalidArgumentError, phrase=None):
    """``x`` as an int if it is an integer (not a bool) ``>= minimum``, else ``error``:
    "``name`` must be ``phrase``, got ``x``", the phrase defaulting to "a positive integer"
    for ``minimum=1`` and "an integer >= k" otherwise."""
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, np.integer)) or x < minimum:
        if phrase is None:
            phrase = "a positive integer" if minimum == 1 else f"an integer >= {minimum}"
        raise error(f"{name} must be {phrase}, got {x!r}")
    return int(x)


def check_rng(rng, name="rng"):
    """``rng`` if it is a ``numpy.random.Generator`` (the only source of randomness)."""
    if not isinstance(rng, np.random.Generator):
        raise InvalidArgumentError(
            f"{name} must be a numpy.random.Generator, got {type(rng).__name__}"
        )
    return rng


def check_state_vector(x, n_states, name, error=InvalidArgumentError):
    """Return ``x`` as a finite float64 vector of shape ``(n_states,)``, or raise ``error``
    naming ``name`` (and the first non-finite index and value)."""
    x = real_array(x, name, error)
    if x.shape != (n_states,):
        raise error(f"{name} must have shape ({n_states},), got {x.shape}")
    if not np.isfinite(x).all():
        i = int(np.argmax(~np.isfinite(x)))
        raise error(f"{name}[{i}] = {x[i]} is not finite")
    return x


def state_weights(c, n_states, name="c"):
    """State weights of an LP objective: uniform ``1/n_states`` for ``None``, else ``c`` as a
    finite vector of shape ``(n_states,)`` (:func:`check_state_vector`)."""
    if c is None:
        return np.full(n_states, 1.0 / n_states)
    return check_state_vector(c, n_states, name)


def check_probability_entries(M, name, row_label, column_label, what, error):
    """Raise ``error`` for the first entry of the CSR array ``M`` that is not finite or is
    negative, naming it as ``name[<row_label(row)>, <column_label>=<column>]``; ``what`` says
    which probabilities they are (e.g. "transition probabilities")."""
    data = M.data
    if not data.size:
        return
    bad = ~np.isfinite(data)
    if bad.any() or data.min() < 0:
        k = int(np.argmax(bad)) if bad.any() else int(np.argmin(data))
        row = int(np.searchsorted(M.indptr, k, side="right") - 1)
        where = f"{name}[{row_label(row)}, {column_label}={M.indices[k]}]"
        if bad.any():
            raise error(f"{where} = {data[k]} is not finite")
        raise error(f"{where} = {data[k]:.6g} is negative; {what} must be >= 0")
