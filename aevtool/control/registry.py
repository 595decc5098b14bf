"""The strategies by their command-line names: ``make_strategy("mpc")`` and the names in ``STRATEGIES``."""
from __future__ import annotations

from .baselines import BASELINES

CONTROLLERS: tuple[str, ...] = ("mpc", *BASELINES)   # the closed-loop strategies (what a car could run)
REFERENCE = "optimal"                                  # the full-horizon optimum every comparison is measured against
STRATEGIES: tuple[str, ...] = (*CONTROLLERS, REFERENCE)


def make_strategy(name: str, **options):
    """A new strategy by its command-line name.

    Parameters
    ----------
    name : str
        One of :data:`STRATEGIES`: ``"mpc"``, ``"propulsion-priority"``, ``"heat-from-start"``,
        ``"distance-preheat"`` or ``"optimal"`` (the full-horizon reference, solved at reset).
    **options
        Passed to the strategy's constructor (e.g. ``threshold_m`` for distance-preheat).

    Returns
    -------
    Strategy
        A fresh strategy object.
    """
    if name == "mpc":
        from .mpc import MPCStrategy

        return MPCStrategy(**options)
    if name == REFERENCE:
        from .optimal.strategy import OptimalStrategy

        return OptimalStrategy(**options)
    if name in BASELINES:
        return BASELINES[name](**options)
    raise ValueError(f"unknown strategy {name!r}; choose one of {', '.join(STRATEGIES)}")
