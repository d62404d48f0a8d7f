r"""Cassandra's POMDP file format (the ``.POMDP`` files of pomdp-solve, SARSOP/APPL, POMDPs.jl
and pomdp-py): reading into a :class:`~theory.pomdp.FinitePOMDP` and writing one out.

The format (Cassandra's "POMDP file format" page, read for this module): a preamble of

.. code-block:: text

    discount: 0.95
    values: reward                  (or cost: every reward is negated)
    states: 2                       (a count, or a list of names)
    actions: listen open-left open-right
    observations: hear-left hear-right
    start: 0.5 0.5                  (optional: a vector, "uniform", one state, or
    start include: s1 s2            uniform over the listed states, or over the others with
    start exclude: s3                "exclude")

then entries, each overriding what came before it for the entries it names:

.. code-block:: text

    T: <action> : <start-state> : <end-state> <prob>
    T: <action> : <start-state>     followed by a row of S probabilities, or "uniform"
    T: <action>                     followed by an S x S matrix, "identity" or "uniform"
    O: <action> : <end-state> : <observation> <prob>
    O: <action> : <end-state>       a row of Z probabilities, or "uniform"
    O: <action>                     an S x Z matrix, "uniform" (or "identity" when Z = S)
    R: <action> : <start-state> : <end-state> : <observation> <value>
    R: <action> : <start-state> : <end-state>   a row of Z values
    R: <action> : <start-state>                 an S x Z matrix of values

where a state, action or observation is a name, an index from 0, or ``*`` (every one), and
``#`` starts a comment. Entries not given are 0 (``T`` and ``O`` rows must then sum to 1,
within ``atol``). A reward may depend on the end state and the observation; the model keeps
the expected reward of a state and an action,

.. math:: R(s, a) = \sum_{s'} T(s' \mid s, a) \sum_o O(o \mid s', a)\, r(a, s, s', o),

which is all that values and policies depend on. :func:`write_pomdp_file` writes that
expected reward (``R: a : s : * : *``), every row of ``T`` and ``O`` and the start vector, with
numbers printed exactly (``repr``), so reading a written file gives the same model.

A file that breaks the format gets :class:`~theory.errors.InvalidModelError` naming the line
and what was expected there.
"""

from __future__ import annotations

import os
import re

import numpy as np

from theory.errors import InvalidArgumentError, InvalidModelError

__all__ = ["bundled_models", "model_path", "parse_pomdp", "read_pomdp_file", "write_pomdp_file"]

_MODELS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "pomdp_models")


def bundled_models():
    """The names of the POMDP files that ship with theorem-check (written by hand from their
    published definitions; each file says where it comes from)."""
    return sorted(f for f in os.listdir(_MODELS) if f.endswith(".POMDP"))


def model_path(name):
    """The path of the bundled POMDP file ``name`` (one of :func:`bundled_models`).

    Examples
    --------
    >>> from theory.pomdp import FinitePOMDP
    >>> FinitePOMDP.from_pomdp_file(model_path("tiger.95.POMDP")).n_states
    2
    """
    if name not in bundled_models():
        raise InvalidArgumentError(f"name must be one of {bundled_models()}, got {name!r}")
    return os.path.join(_MODELS, name)


_KEYWORDS = ("discount", "values", "states", "actions", "observations", "start", "T", "O", "R")


class _Tokens:
    """The file's tokens with their line numbers (``:`` is a token of its own)."""

    def __init__(self, text, source):
        self.source = source
        self.items = []
        for number, line in enumerate(text.splitlines(), 1):
            line = line.split("#", 1)[0]
            for token in re.split(r"\s+", line.replace(":", " : ").strip()):
                if token:
                    self.items.append((token, number))
        self.i = 0

    def error(self, message, line=None):
        if line is None:
            line = self.items[min(self.i, len(self.items) - 1)][1] if self.items else 1
        return InvalidModelError(f"{self.source}, line {line}: {message}")

    def peek(self, ahead=0):
        k = self.i + ahead
        return self.items[k][0] if k < len(self.items) else None

    def line(self):
        return self.items[min(self.i, len(self.items) - 1)][1] if self.items else 1

    def take(self, what="a token"):
        if self.i >= len(self.items):
            raise self.error(f"the file ends where {what} was expected")
        token = self.items[self.i][0]
        self.i += 1
        return token

    def expect(self, literal):
        line = self.line()
        token = self.take(f"{literal!r}")
        if token != literal:
            raise self.error(f"expected {literal!r}, got {token!r}", line)

    def at_entry(self):
        """Whether the next tokens start a preamble line or an entry (``KEYWORD :``, or
        ``start include|exclude :``)."""
        word = self.peek()
        if word == "start" and self.peek(1) in ("include", "exclude"):
            return True
        return word in _KEYWORDS and self.peek(1) == ":"

    def number(self, what):
        line = self.line()
        token = self.take(what)
        try:
            return float(token)
        except ValueError:
            raise self.error(f"expected {what} (a number), got {token!r}", line) from None

    def numbers(self, count, what):
        return np.array([self.number(what) for _ in range(count)])


def _names_or_count(tokens, kind):
    """``states: 3`` or ``states: a b c``: ``(count, names or None)``."""
    tokens.expect(":")
    line = tokens.line()
    words = []
    # a list ends where the next line of the file starts ("WORD :"), whatever the word
    while tokens.peek() not in (None, ":") and tokens.peek(1) != ":" and not tokens.at_entry():
        words.append(tokens.take())
    if not words:
        raise tokens.error(f"{kind}: needs a count or a list of names", line)
    if len(words) == 1 and re.fullmatch(r"\d+", words[0]):
        count = int(words[0])
        if count < 1:
            raise tokens.error(f"{kind}: the count must be positive, got {count}", line)
        return count, None
    if len(set(words)) != len(words):
        repeated = next(w for w in words if words.count(w) > 1)
        raise tokens.error(f"{kind}: the name {repeated!r} is given twice", line)
    return len(words), words


class _Index:
    """Resolves a name, an index or ``*`` to the indices it stands for."""

    def __init__(self, kind, count, names):
        self.kind, self.count = kind, count
        self.lookup = {name: i for i, name in enumerate(names or [])}

    def __call__(self, tokens):
        line = tokens.line()
        return self.resolve(tokens.take(f"a {self.kind}"), line, tokens)

    def resolve(self, token, line, tokens):
        if token == "*":
            return np.arange(self.count)
        if token in self.lookup:
            return np.array([self.lookup[token]])
        if re.fullmatch(r"\d+", token) and int(token) < self.count:
            return np.array([int(token)])
        raise tokens.error(
            f"{token!r} is not a {self.kind} (a name, an index below {self.count}, or *)", line
        )


def _probability_rows(tokens, rows, width, what, identity_ok):
    """``rows`` rows of ``width`` entries: numbers, ``uniform`` or (square only) ``identity``."""
    if tokens.peek() == "uniform":
        tokens.take()
        return np.full((rows, width), 1.0 / width)
    if tokens.peek() == "identity":
        line = tokens.line()
        tokens.take()
        if not identity_ok or rows != width:
            raise tokens.error(f"identity is not a {rows} x {width} {what}", line)
        return np.eye(width)
    return tokens.numbers(rows * width, f"an entry of the {what}").reshape(rows, width)


def parse_pomdp(text, *, source="<text>", atol=1e-6):
    """A :class:`~theory.pomdp.FinitePOMDP` from the text of a POMDP file (module docstring).

    ``source`` names the text in error messages; ``atol`` is the tolerance on the sums of the
    rows of ``T``, ``O`` and the start vector (files print rounded probabilities)."""
    from theory.pomdp import FinitePOMDP

    tokens = _Tokens(text, source)
    preamble = {}
    start_spec = None
    while tokens.peek() is not None and tokens.peek() not in ("T", "O", "R"):
        line = tokens.line()
        word = tokens.take()
        if word == "start":
            mode = None
            if tokens.peek() in ("include", "exclude"):
                mode = tokens.take()
            tokens.expect(":")
            words = []
            while tokens.peek() is not None and not tokens.at_entry():
                words.append((tokens.take(), tokens.items[tokens.i - 1][1]))
            start_spec = (mode, words, line)
            continue
        if word not in _KEYWORDS or word in ("T", "O", "R"):
            raise tokens.error(
                f"expected a preamble line (discount:, values:, states:, "
                f"actions:, observations:, start:), got {word!r}",
                line,
            )
        if word in preamble:
            raise tokens.error(f"{word}: is given twice", line)
        if word == "discount":
            tokens.expect(":")
            preamble[word] = tokens.number("the discount")
        elif word == "values":
            tokens.expect(":")
            kind = tokens.take("reward or cost")
            if kind not in ("reward", "cost"):
                raise tokens.error(f"values: must be reward or cost, got {kind!r}", line)
            preamble[word] = kind
        else:
            preamble[word] = _names_or_count(tokens, word)
    for needed in ("discount", "states", "actions", "observations"):
        if needed not in preamble:
            raise tokens.error(f"the preamble has no {needed}: line")
    (S, state_names), (A, action_names), (Z, observation_names) = (
        preamble[k] for k in ("states", "actions", "observations")
    )
    state, action, observation = (
        _Index("state", S, state_names),
        _Index("action", A, action_names),
        _Index("observation", Z, observation_names),
    )
    T = np.zeros((A, S, S))
    O = np.zeros((A, S, Z))
    r = np.zeros((A, S, S, Z))
    # the line of the last entry that wrote each row of T and O, for the row-sum errors
    written = {"T": np.zeros((A, S), dtype=np.int64), "O": np.zeros((A, S), dtype=np.int64)}
    probabilities = {"T": (T, state, "transition"), "O": (O, observation, "observation")}
    while tokens.peek() is not None:
        line = tokens.line()
        kind = tokens.take()
        if kind not in ("T", "O", "R"):
            raise tokens.error(f"expected an entry (T:, O: or R:), got {kind!r}", line)
        tokens.expect(":")
        a = action(tokens)
        if kind in probabilities:
            matrix, column, what = probabilities[kind]
            rows = _probability_entry(tokens, matrix, a, state, column, what)
            written[kind][np.ix_(a, rows)] = line
        else:
            tokens.expect(":")
            s = state(tokens)
            if tokens.peek() != ":":
                r[np.ix_(a, s)] = tokens.numbers(S * Z, "a reward").reshape(S, Z)
                continue
            tokens.expect(":")
            s2 = state(tokens)
            if tokens.peek() != ":":
                r[np.ix_(a, s, s2)] = tokens.numbers(Z, "a reward")
                continue
            tokens.expect(":")
            o = observation(tokens)
            r[np.ix_(a, s, s2, o)] = tokens.number("a reward")
    if preamble.get("values", "reward") == "cost":
        r = -r
    _check_rows(tokens, T, "T", "the transitions from state", atol, written["T"])
    _check_rows(tokens, O, "O", "the observations in end state", atol, written["O"])
    # R(s, a) = sum_{s'} T(s'|s,a) sum_o O(o|s',a) r(a, s, s', o); where r does not depend on
    # (s', o) it is R(s, a) itself, taken exactly (the expectation would round it)
    expected = np.einsum("ast,atz,astz->sa", T, O, r)
    flat = r.reshape(A, S, S * Z)
    constant = (flat == flat[:, :, :1]).all(axis=2)
    expected = np.where(constant.T, flat[:, :, 0].T, expected)
    initial = _start(tokens, start_spec, S, state, atol)
    names = None
    if state_names or action_names or observation_names:
        names = {
            "states": state_names or [str(i) for i in range(S)],
            "actions": action_names or [str(i) for i in range(A)],
            "observations": observation_names or [str(i) for i in range(Z)],
        }
    return FinitePOMDP.from_dense(
        T, expected, O, preamble["discount"], initial=initial, names=names, atol=atol
    )


def _probability_entry(tokens, M, a, state, column, what):
    """The rest of a ``T:`` or ``O:`` entry after its action, written into ``M[a]`` (rows:
    states; columns: ``column``'s kind): a whole matrix, one row, or one number. Returns the
    rows it wrote."""
    rows, width = M.shape[1], M.shape[2]
    if tokens.peek() != ":":
        M[a] = _probability_rows(tokens, rows, width, f"{what} matrix", True)
        return np.arange(rows)
    tokens.expect(":")
    s = state(tokens)
    if tokens.peek() != ":":
        M[np.ix_(a, s)] = _probability_rows(tokens, 1, width, f"{what} row", False)[0]
        return s
    tokens.expect(":")
    article = "an" if what[0] in "aeiou" else "a"
    to = column(tokens)  # read before the number (an assignment evaluates its value first)
    M[np.ix_(a, s, to)] = tokens.number(f"{article} {what} probability")
    return s


def _check_rows(tokens, M, letter, what, atol, written):
    sums = M.sum(axis=2)
    bad = np.argwhere(np.abs(sums - 1.0) > atol)
    if bad.size:
        a, s = bad[0]
        where = (
            f"the entry of line {written[a, s]} leaves"
            if written[a, s]
            else f"no {letter}: entry gives"
        )
        raise tokens.error(
            f"{letter}: {where} {what} {s} under action {a} summing to {float(sums[a, s])!r}, "
            f"not 1 (within {atol:g}); entries not given are 0",
            line=written[a, s] or None,
        )


def _start(tokens, spec, S, state, atol):
    if spec is None:
        return None
    mode, words, line = spec
    if mode is None and len(words) == 1 and words[0][0] == "uniform":
        return np.full(S, 1.0 / S)
    if mode is None and len(words) == S and all(_is_number(w) for w, _ in words):
        p = np.array([float(w) for w, _ in words])
        if abs(p.sum() - 1.0) > atol or (p < 0).any():
            raise tokens.error(f"start: the vector sums to {p.sum()!r}, not 1", line)
        return p
    if mode is None and len(words) != 1:
        raise tokens.error(
            f"start: expected {S} probabilities, 'uniform' or one state, got {len(words)} tokens",
            line,
        )
    chosen = set()
    for word, word_line in words:
        chosen.update(state.resolve(word, word_line, tokens).tolist())
    keep = sorted(chosen) if mode != "exclude" else sorted(set(range(S)) - chosen)
    if not keep:
        raise tokens.error("start exclude: leaves no state", line)
    p = np.zeros(S)
    p[keep] = 1.0 / len(keep)
    return p


def _is_number(word):
    try:
        float(word)
    except ValueError:
        return False
    return True


def read_pomdp_file(path, *, atol=1e-6):
    """:func:`parse_pomdp` of the file at ``path``."""
    path = os.fspath(path)
    try:
        with open(path, encoding="utf-8") as file:
            text = file.read()
    except OSError as error:
        raise InvalidArgumentError(f"path: cannot read {path!r}: {error.strerror}") from None
    return parse_pomdp(text, source=path, atol=atol)


def _name(word):
    """A name the format can read back: no whitespace, ``:``, ``#`` or ``*``, not a number."""
    return bool(re.fullmatch(r"[^\s:#*]+", word)) and not _is_number(word)


def write_pomdp_file(pomdp, path):
    """Write ``pomdp`` to ``path`` in the POMDP file format (module docstring): its names if
    every one can be read back as a name, else counts; the expected rewards; numbers exact."""
    S, A, Z = pomdp.n_states, pomdp.n_actions, pomdp.n_observations
    names = pomdp.names or {}
    lists = {}
    for kind, count in (("states", S), ("actions", A), ("observations", Z)):
        given = list(names.get(kind) or [])
        usable = len(given) == count and all(_name(str(w)) for w in given)
        lists[kind] = [str(w) for w in given] if usable else None

    def header(kind, count):
        return f"{kind}: " + (" ".join(lists[kind]) if lists[kind] else str(count))

    T = pomdp.mdp.P.toarray().reshape(S, A, S)
    O = pomdp.O.toarray().reshape(S, A, Z)  # row s' * A + a
    R = pomdp.mdp.R
    lines = [
        "# written by theorem-check (theory.pomdp_file.write_pomdp_file)",
        f"discount: {float(pomdp.mdp.gamma)!r}",
        "values: reward",
        header("states", S),
        header("actions", A),
        header("observations", Z),
        "start: " + " ".join(repr(float(p)) for p in pomdp.initial),
        "",
    ]
    for a in range(A):
        for s in range(S):
            lines.append(f"T: {a} : {s}")
            lines.append(" ".join(repr(float(p)) for p in T[s, a]))
    for a in range(A):
        for s2 in range(S):
            lines.append(f"O: {a} : {s2}")
            lines.append(" ".join(repr(float(p)) for p in O[s2, a]))
    for a in range(A):
        for s in range(S):
            lines.append(f"R: {a} : {s} : * : * {float(R[s, a])!r}")
    text = "\n".join(lines) + "\n"
    path = os.fspath(path)
    try:
        with open(path, "w", encoding="utf-8") as file:
            file.write(text)
    except OSError as error:
        raise InvalidArgumentError(f"path: cannot write {path!r}: {error.strerror}") from None
