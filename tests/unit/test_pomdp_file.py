"""Cassandra's POMDP file format: the Tiger file gives its published values, every construct
of the format reads as its definition, written files read back as the same model, and a bad
file is refused with its line."""

import numpy as np
import pytest

from solvers.pomdp import belief_tree_value, value_iteration
from theory.errors import InvalidModelError
from theory.pomdp import FinitePOMDP, random_pomdp, tiger
from theory.pomdp_file import model_path, parse_pomdp


@pytest.mark.parametrize("horizon, value", [(1, -1.0), (2, -1.95), (3, 2.3098)])
def test_the_tiger_file_gives_its_published_values(horizon, value):
    """Kaelbling, Littman & Cassandra's Tiger at gamma = 0.95 from b = 1/2, by incremental
    pruning and by the belief tree (two methods), through the public API."""
    pomdp = FinitePOMDP.from_pomdp_file(model_path("tiger.95.POMDP"))
    assert pomdp.names["actions"] == ("listen", "open-left", "open-right")
    pruned = value_iteration(pomdp, horizon).values([0.5, 0.5])[0]
    tree = belief_tree_value(pomdp, [0.5, 0.5], horizon)[0]
    assert pruned == pytest.approx(value, abs=1e-9)
    assert tree == pytest.approx(value, abs=1e-9)


def test_the_tiger_file_is_the_built_in_tiger():
    pomdp = FinitePOMDP.from_pomdp_file(model_path("tiger.95.POMDP"))
    built = tiger()
    assert np.array_equal(pomdp.mdp.P.toarray(), built.mdp.P.toarray())
    assert np.array_equal(pomdp.mdp.R, built.mdp.R)
    assert np.allclose(pomdp.O.toarray(), built.O.toarray(), rtol=0, atol=1e-15)
    assert np.array_equal(pomdp.initial, built.initial)


EVERY_CONSTRUCT = """
# counts for the states, names for the rest; costs, not rewards
discount: 0.9
values: cost
states: 3
actions: stay go
observations: dark light   # a trailing comment
start include: 0 2

T: stay
identity
T: go : * : 1 1.0          # every state to 1 ...
T: go : 1
0.5 0 0.5                  # ... except 1, which moves on
T: go : 2 : 1 0.25
T: go : 2 : 0 0.75
T: go : 2 : 2 0.0
O: *
uniform
O: go : 1 : dark 0.9
O: go : 1 : light 0.1
O: stay
1 0
0 1
0.5 0.5
R: stay : * : * : * 1
R: go : 0
2 2
4 8
2 2
R: go : 2 : 1
6 10
"""


def test_every_construct_reads_as_its_definition():
    pomdp = parse_pomdp(EVERY_CONSTRUCT)
    S, A = 3, 2
    T = np.zeros((A, S, S))
    T[0] = np.eye(3)
    T[1, 0, 1] = 1.0
    T[1, 1] = [0.5, 0.0, 0.5]
    T[1, 2] = [0.75, 0.25, 0.0]
    O = np.full((A, S, 2), 0.5)
    O[1, 1] = [0.9, 0.1]
    O[0] = [[1, 0], [0, 1], [0.5, 0.5]]
    # costs are negated; R(s, a) is the expectation over (s', o)
    R = np.zeros((S, A))
    R[:, 0] = -1.0
    # go from 0: to 1 surely, where O = (0.9, 0.1) and the costs are (4, 8)
    R[0, 1] = -(0.9 * 4 + 0.1 * 8)
    # go from 2: to 0 (cost 0) w.p. 0.75, to 1 w.p. 0.25 with O = (0.9, 0.1), costs (6, 10)
    R[2, 1] = -(0.25 * (0.9 * 6 + 0.1 * 10))
    assert np.array_equal(pomdp.mdp.P.toarray().reshape(S, A, S).transpose(1, 0, 2), T)
    assert np.array_equal(pomdp.O.toarray().reshape(S, A, 2).transpose(1, 0, 2), O)
    assert np.allclose(pomdp.mdp.R, R, rtol=0, atol=1e-15)
    assert np.array_equal(pomdp.initial, [0.5, 0.0, 0.5])
    assert pomdp.mdp.gamma == 0.9
    assert pomdp.names["states"] == ("0", "1", "2")
    assert pomdp.names["observations"] == ("dark", "light")


@pytest.mark.parametrize(
    "start, expected",
    [
        ("start: 0.2 0.3 0.5", [0.2, 0.3, 0.5]),
        ("start: uniform", [1 / 3, 1 / 3, 1 / 3]),
        ("start: b", [0.0, 1.0, 0.0]),
        ("start exclude: a", [0.0, 0.5, 0.5]),
        ("start include: a c", [0.5, 0.0, 0.5]),
    ],
)
def test_every_start_form(start, expected):
    text = f"discount: 0.5\nstates: a b c\nactions: 1\nobservations: 1\n{start}\n"
    text += "T: * identity\nO: * uniform\n"
    assert np.allclose(parse_pomdp(text).initial, expected, rtol=0, atol=1e-15)


@pytest.mark.parametrize("seed", range(4))
def test_a_written_file_reads_back_as_the_same_model(seed, tmp_path):
    rng = np.random.default_rng(seed)
    pomdp = random_pomdp(rng, 2 + seed, 2 + seed % 2, 3, n_successors=2)
    for model in (pomdp, tiger()):
        path = tmp_path / "model.POMDP"
        model.to_pomdp_file(path)
        back = FinitePOMDP.from_pomdp_file(path, atol=1e-12)
        assert np.array_equal(back.mdp.P.toarray(), model.mdp.P.toarray())
        assert np.array_equal(back.O.toarray(), model.O.toarray())
        assert np.array_equal(back.mdp.R, model.mdp.R)
        assert np.array_equal(back.initial, model.initial)
        assert back.mdp.gamma == model.mdp.gamma
        assert back.names == model.names


PREAMBLE = "discount: 0.9\nstates: a b\nactions: x\nobservations: o p\n"


@pytest.mark.parametrize(
    "text, message",
    [
        (PREAMBLE + "T: x : a : c 1.0\n", r"line 5: 'c' is not a state"),
        (
            PREAMBLE + "T: x\n1 0\n0.5 0.4\nO: x uniform\n",
            r"line 5: T: the entry of line 5 leaves the transitions from state 1 under action 0 "
            r"summing to 0.9",
        ),
        (PREAMBLE + "O: x uniform\n", r"no T: entry gives the transitions from state 0"),
        ("states: a b\nactions: x\nobservations: o\nT: x identity\n", "no discount"),
        (PREAMBLE + "T: x : a\n1 zero\n", r"line 6: expected .*transition row.*'zero'"),
        (PREAMBLE + "T: x\n1 0\n", "the file ends"),
        (
            "discount: 0.9\nstates: a b\nactions: x\nobservations: o p q\nO: x identity\n",
            r"line 5: identity is not a 2 x 3 observation matrix",
        ),
        ("discount: 0.9\nstates: a a\n", r"line 2: states: the name 'a' is given twice"),
        (PREAMBLE + "Q: x\n", r"line 5: expected a preamble line .* got 'Q'"),
        (PREAMBLE + "T: x identity\nO: x uniform\nQ: x\n", r"line 7: expected an entry"),
        ("discount: 0.9\nvalues: profit\n", r"line 2: values: must be reward or cost"),
        (PREAMBLE + "start: 0.5 0.6\nT: x identity\nO: x uniform\n", r"line 5: start: .*sums"),
    ],
)
def test_a_bad_file_is_refused_with_its_line(text, message):
    with pytest.raises(InvalidModelError, match=message):
        parse_pomdp(text, source="bad.POMDP")


def test_a_missing_file_is_named(tmp_path):
    from theory.errors import InvalidArgumentError

    with pytest.raises(InvalidArgumentError, match="cannot read .*nowhere.POMDP"):
        FinitePOMDP.from_pomdp_file(tmp_path / "nowhere.POMDP")
