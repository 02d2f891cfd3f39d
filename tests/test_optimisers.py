"""The ask/tell optimisers over theta' (nevergrad): bounds, budget, determinism, pickling."""

import pickle

import numpy as np
import pytest

from arrl.learning.optimisers import OPTIMISERS, ThetaOptimiser

LOW = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
HIGH = np.array([3.0, 15.0, 0.1, 0.1, 0.1, 0.1, 0.05])
TARGET = np.array([1.0, 12.0, 0.05, 0.02, 0.01, 0.03, 0.04])


def sphere(theta):
    return float(np.sum(((theta - TARGET) / (HIGH - LOW)) ** 2))


def ask_and_tell(opt, n):
    """The next n asks, each told its sphere value."""
    out = []
    for _ in range(n):
        theta = opt.ask()
        out.append(theta)
        opt.tell(sphere(theta))
    return np.array(out)


@pytest.mark.parametrize("name", sorted(OPTIMISERS))
def test_asks_stay_in_bounds_and_improve(name):
    budget = 15 if name == "bo" else 40  # a Gaussian process fit per step: keep BO short
    opt = ThetaOptimiser(name, LOW, HIGH, budget=budget, seed=0)
    first = None
    for _ in range(budget):
        theta = opt.ask()
        assert np.all(theta >= LOW) and np.all(theta <= HIGH)
        value = sphere(theta)
        first = value if first is None else first
        opt.tell(value)
    assert opt.exhausted
    assert sphere(opt.recommend()) < first
    np.testing.assert_array_equal(opt.ask(), opt.recommend())  # past the budget: the recommendation


# BO's Gaussian process takes 17 s here: in the integration run (bash scripts/test.sh --all)
@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.integration) if n == "bo" else n
                                  for n in sorted(OPTIMISERS)])
def test_same_seed_same_asks_and_pickle_continues(name):
    run = ask_and_tell
    a, b = ThetaOptimiser(name, LOW, HIGH, 12, seed=3), ThetaOptimiser(name, LOW, HIGH, 12, seed=3)
    np.testing.assert_array_equal(run(a, 5), run(b, 5))
    c = pickle.loads(pickle.dumps(a))
    np.testing.assert_array_equal(run(a, 4), run(c, 4))


def test_bad_names_and_tell_without_ask():
    with pytest.raises(ValueError):
        ThetaOptimiser("adam", LOW, HIGH, 10, 0)
    with pytest.raises(RuntimeError):
        ThetaOptimiser("cmaes", LOW, HIGH, 10, 0).tell(1.0)


def test_cma_restarts_are_seeded_pickle_and_improve():
    asks = ask_and_tell
    make = lambda restarts: ThetaOptimiser("cmaes", LOW, HIGH, 60, seed=1, sigma=0.5, restarts=restarts)  # noqa: E731
    multi = make(3)
    first = asks(multi, 6)
    np.testing.assert_array_equal(asks(make(3), 6), first)  # seeded
    assert not np.array_equal(asks(make(1), 6), first)  # a portfolio, not the single CMA
    rest = asks(pickle.loads(pickle.dumps(multi)), 54)
    assert np.all(rest >= LOW) and np.all(rest <= HIGH)
    assert sphere(rest[-1]) < np.median([sphere(t) for t in first])
    with pytest.raises(ValueError, match="only for cmaes"):
        ThetaOptimiser("tbpsa", LOW, HIGH, 10, 0, restarts=2)
