"""Ask/tell black-box optimisers over the base controller's theta' (nevergrad).

The optimiser works in the unit cube; theta' = low + u (high - low), so one step size fits
parameters whose ranges differ by orders of magnitude (omega in rad/s, gains in [0, 0.1]).
"""

from __future__ import annotations

import warnings

import numpy as np

# our names -> nevergrad registry names (the paper's three optimisers, section III-D)
OPTIMISERS = {"cmaes": "CMA", "tbpsa": "TBPSA", "bo": "BO"}


class ThetaOptimiser:
    """One nevergrad optimiser over a box, one worker, a budget of tells.

    Args:
        name: "cmaes", "tbpsa" or "bo".
        low, high: the bounds of theta'.
        budget: number of tells; past it, :meth:`ask` returns the recommendation.
        seed: seeds the optimiser's random state.
        theta0: the initial point (the centre of the box when None).
        sigma: initial step size in the unit cube.
        restarts: CMA only; > 1 runs that many CMA-ES side by side (the first from theta0, the
            others from random points), alternating asks for the first third of the budget, after
            which the best one continues alone (nevergrad's ConfPortfolio). A single CMA converges
            to the basin it starts in; the walking gaits' basins are narrow.
    """

    def __init__(self, name: str, low, high, budget: int, seed: int, theta0=None, sigma: float = 0.2,
                 restarts: int = 1):
        if name not in OPTIMISERS:
            raise ValueError(f"unknown optimiser {name!r}; choose from {', '.join(OPTIMISERS)}")
        if budget < 1:
            raise ValueError(f"optimiser budget must be >= 1, got {budget}")
        if restarts < 1 or (restarts > 1 and name != "cmaes"):
            raise ValueError(f"restarts must be >= 1, and > 1 only for cmaes; got {restarts} for {name}")
        self.name = name
        self.low, self.high = np.asarray(low, float), np.asarray(high, float)
        span = self.high - self.low
        self._span = np.where(span > 0, span, 1.0)
        u0 = 0.5 * np.ones_like(self.low) if theta0 is None else self._to_unit(theta0)
        import nevergrad as ng  # here: a second to import, and the CLI reads OPTIMISERS at start-up

        param = ng.p.Array(init=np.clip(u0, 0.0, 1.0), lower=0.0, upper=1.0).set_mutation(sigma=sigma)
        param.random_state = np.random.RandomState(seed)
        family = ng.optimizers.registry[OPTIMISERS[name]]
        if restarts > 1:
            cma = ng.optimizers.ParametrizedCMA
            family = ng.optimizers.ConfPortfolio(
                optimizers=[cma()] + [cma(random_init=True) for _ in range(restarts - 1)], warmup_ratio=1 / 3)
        self._opt = family(parametrization=param, budget=budget, num_workers=1)
        self.budget = budget
        self.n_told = 0
        self._pending = None

    def _to_unit(self, theta) -> np.ndarray:
        return (np.asarray(theta, float) - self.low) / self._span

    def _from_unit(self, u) -> np.ndarray:
        return self.low + np.clip(np.asarray(u, float), 0.0, 1.0) * (self.high - self.low)

    @property
    def exhausted(self) -> bool:
        return self.n_told >= self.budget

    def ask(self) -> np.ndarray:
        """The next theta' to try (the recommendation once the budget is spent)."""
        if self.exhausted:
            return self.recommend()
        if self._pending is None:
            self._pending = self._opt.ask()
        return self._from_unit(self._pending.value)

    def tell(self, fitness: float) -> None:
        """Report the fitness (lower is better) of the theta' from the last :meth:`ask`."""
        if self._pending is None:
            raise RuntimeError("tell() without a pending ask()")
        with warnings.catch_warnings():
            # nevergrad feeds pycma one candidate at a time; pycma flags the injected
            # initial point as "orphanated" although nevergrad keeps track of it
            warnings.filterwarnings("ignore", message="orphanated injected solution")
            self._opt.tell(self._pending, float(fitness))
        self._pending = None
        self.n_told += 1

    def recommend(self) -> np.ndarray:
        return self._from_unit(self._opt.provide_recommendation().value)
