"""Which chargers of a trip to stop at, and to what SoC: dynamic programming over the stops.

A trip runs from its start (SoC, the pack's temperature) along a route to its destination past chargers at known
positions, each with its power and detour. Driving the route takes the same time whichever chargers are used, so the
door-to-door time is the driving time plus, for each stop, its detour and its charge. A stop's charge takes the time
the charging model (:func:`aevtool.sim.charge.charge`) gives from the arrival SoC to the departure SoC at the
charger's power with the coldest cell at its arrival temperature: tabulated once per trip (:func:`charge_table`) on
grids of arrival SoC and temperature, and read linearly between them.

The departure SoCs lie on a grid (``departure_socs``), so a plan is a sequence of (charger, departure SoC on the
grid), except that the last stop may also charge just to what the rest of the trip needs plus the reserve
(:func:`final_soc`, as route planners do). Dynamic programming finds the fastest over every such sequence: the state
is the charger last stopped at and the SoC it was left with; every later charger, and the destination, can follow,
so long as the SoC on arrival stays at or above the reserve. (A MILP would be the tool for a trip whose charge time
were a convex function of the SoCs; here the time comes from the charging model's table, which DP takes as it is.)
:func:`brute_force_stops` tries every subset of the chargers with every such SoC at each, for tests.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Callable

import numpy as np

from ..params import Params

DETOUR_SPEED_MPS = 50.0 / 3.6      # to a charger off the road and back: town streets
DEFAULT_RESERVE = 0.10             # the SoC kept on arrival at a charger and at the destination


@dataclass(frozen=True)
class Station:
    """A charger a trip can stop at.

    Attributes
    ----------
    name : str
        Its name.
    position_m : float
        Distance along the route, m.
    power_kW : float
        The charger's DC power, kW.
    detour_m : float
        The distance off the route and back, m.
    """

    name: str
    position_m: float
    power_kW: float
    detour_m: float = 0.0


@dataclass(frozen=True)
class ChargeTable:
    """Charge times of the charging model: ``time_s[p, t, a, d]`` from ``arrival_socs[a]`` to ``departure_socs[d]`` at
    ``powers_kW[p]`` with the pack soaked at ``temps_K[t]`` (NaN where the departure SoC is not above the arrival's
    or was not reached)."""

    powers_kW: tuple[float, ...]
    temps_K: tuple[float, ...]
    arrival_socs: tuple[float, ...]
    departure_socs: tuple[float, ...]
    time_s: np.ndarray

    def charge_s(self, power_kW: float, coldest_K: float, arrival_soc: float, departure_soc: float) -> float:
        """The time to charge from `arrival_soc` to `departure_soc` at a tabulated power with the coldest cell at
        `coldest_K` (K), s: linear in temperature and arrival SoC between the table's nodes, held at its edges; a
        departure SoC between the table's is read linearly between its neighbours (below the lowest one above the
        arrival, between the arrival's zero and that one); inf where the table has no charge to that SoC."""
        dep = self.departure_socs
        if power_kW not in self.powers_kW or not departure_soc <= dep[-1] + 1e-12:
            raise ValueError(f"the charge table holds the powers {self.powers_kW} kW and departure SoCs up to "
                             f"{dep[-1]:g}, not {power_kW:g} kW to {departure_soc:g}")
        if departure_soc <= arrival_soc:
            return 0.0 if math.isclose(departure_soc, arrival_soc) else math.inf
        p = self.powers_kW.index(power_kW)
        hi = next(d for d, x in enumerate(dep) if x >= departure_soc - 1e-12)
        t_hi = self._node_s(p, hi, coldest_K, arrival_soc)
        if math.isclose(dep[hi], departure_soc, abs_tol=1e-12):
            return t_hi
        x_lo, t_lo = arrival_soc, 0.0
        if hi > 0 and dep[hi - 1] > arrival_soc:
            x_lo, t_lo = dep[hi - 1], self._node_s(p, hi - 1, coldest_K, arrival_soc)
        return float(np.interp(departure_soc, (x_lo, dep[hi]), (t_lo, t_hi)))

    def fastest_s_per_soc(self) -> float:
        """The least time the table takes per unit of SoC, s: no charge of it is faster (a bound for searches)."""
        a = np.asarray(self.arrival_socs)[:, None]
        d = np.asarray(self.departure_socs)[None, :]
        span = np.where(d > a, d - a, np.nan)
        with np.errstate(invalid="ignore"):
            rate = self.time_s / span
        return float(np.nanmin(rate))

    def _node_s(self, p: int, d: int, coldest_K: float, arrival_soc: float) -> float:
        """The time to the table's departure SoC `d` at power `p`, s (inf where it has none)."""
        socs, rows = self._below(p, d)
        by_temp = [np.interp(arrival_soc, socs, r) for r in rows] if len(socs) else [math.nan] * len(self.temps_K)
        t = float(np.interp(coldest_K, self.temps_K, by_temp))
        return t if math.isfinite(t) else math.inf

    def _below(self, p: int, d: int) -> tuple[np.ndarray, np.ndarray]:
        """The arrival SoCs below departure SoC `d` and their times at power `p`, one row per temperature (taken from
        the table once: a planner reads them tens of thousands of times)."""
        cache = self.__dict__.setdefault("_below_cache", {})   # frozen: kept beside the fields
        if (p, d) not in cache:
            socs = np.asarray(self.arrival_socs)
            below = socs < self.departure_socs[d]
            cache[(p, d)] = (socs[below], self.time_s[p, :, :, d][:, below])
        return cache[(p, d)]


def charge_table(params: Params, powers_kW, temps_K, arrival_socs, departure_socs, ambient_K: float,
                 dt_s: float = 10.0) -> ChargeTable:
    """Tabulate the charging model's time (:func:`aevtool.sim.charge.charge`) once per trip: one charge per power,
    temperature and arrival SoC, from a pack soaked at that temperature up to the largest departure SoC, read where it
    crosses each departure SoC.

    Parameters
    ----------
    params : Params
        Parameter set.
    powers_kW, temps_K, arrival_socs, departure_socs : sequences of float
        The grids: charger powers (kW), coldest-cell temperatures on arrival (K), arrival and departure SoCs.
    ambient_K : float
        Ambient while charging, K.
    dt_s : float
        The charges' step, s.
    """
    from ..sim.charge import charge
    from ..sim.plant import initial_state

    powers, temps = tuple(float(p) for p in powers_kW), tuple(sorted(float(t) for t in temps_K))
    arr, dep = tuple(sorted(float(a) for a in arrival_socs)), tuple(sorted(float(d) for d in departure_socs))
    table = np.full((len(powers), len(temps), len(arr), len(dep)), np.nan)
    for (p, kw), (t, temp), (a, soc) in itertools.product(enumerate(powers), enumerate(temps), enumerate(arr)):
        if soc >= dep[-1]:
            continue
        run = charge(params, initial_state(0.0, soc, temp, ambient_K), ambient_K, target_soc=dep[-1],
                     charger_W=kw * 1e3, dt=dt_s)
        ts = run.timeseries
        times, socs = np.r_[ts["time_s"].to_numpy(), run.summary["duration_s"]], np.r_[ts["soc"].to_numpy(),
                                                                                      run.summary["final_soc"]]
        for d, target in enumerate(dep):
            if soc < target <= socs[-1]:
                table[p, t, a, d] = float(np.interp(target, socs, times))
    return ChargeTable(powers, temps, arr, dep, table)


@dataclass
class Stop:
    """One planned stop: the station, the SoC on arrival and on leaving, and the charge's time (s)."""

    station: Station
    arrival_soc: float
    departure_soc: float
    charge_s: float


@dataclass
class StopPlan:
    """A trip's stops, and what they cost.

    Attributes
    ----------
    stops : list of Stop
        In the order driven.
    charge_s : float
        Time charging, s.
    detour_s : float
        Time on the detours to the chargers, s.
    arrival_soc : float
        SoC on arrival at the destination.
    feasible : bool
        Whether any plan keeps the reserve (False: `stops` is empty and the times are inf).
    """

    stops: list[Stop] = field(default_factory=list)
    charge_s: float = math.inf
    detour_s: float = math.inf
    arrival_soc: float = math.nan
    feasible: bool = False

    @property
    def stop_time_s(self) -> float:
        """Charging plus detours, s: what the stops add to the driving time."""
        return self.charge_s + self.detour_s


@dataclass(frozen=True)
class PackEnergy:
    """The SoC the cells' energy takes: their chemical energy from empty, ``energy_J[i]`` at ``socs[i]`` (J,
    increasing). At a low SoC a joule takes more SoC than at a high one (the OCV is lower there), which a
    constant energy per unit SoC would miss by about 0.005 SoC on a leg of a winter trip.

    Attributes
    ----------
    socs : tuple of float
        SoCs from 0 to 1.
    energy_J : tuple of float
        The cells' chemical energy from SoC 0 to each, J.
    """

    socs: tuple[float, ...]
    energy_J: tuple[float, ...]

    @classmethod
    def of_battery(cls, battery, step: float = 0.01) -> "PackEnergy":
        """The pack's own (:func:`aevtool.models.battery.chemical_energy_J`: capacity times OCV over SoC)."""
        from ..models.battery import chemical_energy_J

        socs = np.linspace(0.0, 1.0, int(round(1.0 / step)) + 1)
        return cls(tuple(socs), tuple(float(chemical_energy_J(battery, 0.0, x)) for x in socs))

    @classmethod
    def linear(cls, J_per_soc: float) -> "PackEnergy":
        """A pack whose every unit of SoC holds `J_per_soc` J."""
        return cls((0.0, 1.0), (0.0, float(J_per_soc)))

    @cached_property
    def _curve(self) -> tuple[np.ndarray, np.ndarray, float, float]:
        """The curve as arrays, the energy per SoC of its first step and of its steepest (J), taken once: the planner
        and the trip's check on the way read it at every step."""
        x, e = np.asarray(self.socs, float), np.asarray(self.energy_J, float)
        return x, e, float(e[1] / x[1]), float(np.max(np.diff(e) / np.diff(x)))

    def after(self, soc, used_J):
        """The SoC left after the cells give `used_J` (J) from `soc` (either may be an array); below empty, at the
        energy per SoC of the curve's first step."""
        x, energy, slope, _ = self._curve
        e = np.interp(soc, x, energy) - np.asarray(used_J, float)
        out = np.where(e >= 0.0, np.interp(e, energy, x), e / slope)
        return float(out) if np.ndim(out) == 0 else out

    def least_soc(self, hi: float, lo: float) -> float:
        """The least SoC any charge could add to hold the energy between SoC `lo` and `hi`: that energy at the curve's
        steepest (J per unit SoC at the highest OCV)."""
        x, e, _, steepest = self._curve
        return float(np.interp(hi, x, e) - np.interp(lo, x, e)) / steepest

    def before(self, soc: float, used_J: float) -> float:
        """The SoC to start from to have `soc` left after the cells give `used_J` (J)."""
        x, e, _, _ = self._curve
        return float(np.interp(np.interp(soc, x, e) + used_J, e, x, right=math.inf))


def as_pack(pack) -> PackEnergy:
    """`pack` as a PackEnergy (a float is the J per unit SoC of a linear pack)."""
    return pack if isinstance(pack, PackEnergy) else PackEnergy.linear(pack)


def half_detour_J(station: Station, per_m: float) -> float:
    """The energy one way of a station's detour takes (off the road, or back onto it) at `per_m` J/m."""
    return 0.5 * station.detour_m * per_m


def plan_stops(stations: list[Station], length_m: float, energy_J_at: Callable[[float], float], pack,
               start_soc: float, table: ChargeTable, arrival_temp_K: Callable[[Station], float],
               reserve: float = DEFAULT_RESERVE, departure_socs=None, detour_J_per_m: float | None = None,
               stop_penalty_s: float = 0.0, heating_J: Callable[[Station], float] | None = None,
               last_to_need: bool = True) -> StopPlan:
    """The fastest stops of a trip by dynamic programming (module docstring).

    Parameters
    ----------
    stations : list of Station
        The chargers along the route (any order).
    length_m : float
        The route's length, m.
    energy_J_at : callable
        The pack energy used from the start to a position (m), J (non-decreasing).
    pack : PackEnergy or float
        The SoC the cells' energy takes (a float: J per unit of SoC throughout).
    start_soc : float
        SoC at the start.
    table : ChargeTable
        The charge times (:func:`charge_table`), with every station's power.
    arrival_temp_K : callable
        The coldest cell's temperature on arrival at a station, K.
    reserve : float
        The least SoC on arrival at a charger and at the destination.
    departure_socs : sequence of float, optional
        The SoCs a stop may charge to (default the table's).
    detour_J_per_m : float, optional
        Energy per metre of detour, J/m (default the route's mean).
    stop_penalty_s : float
        A cost added per stop, s (not counted in the plan's times): large, it finds the fewest stops first.
    heating_J : callable, optional
        The energy that heating the pack for a station takes on the way there (a strategy that pre-heats), beyond
        driving, J.
    last_to_need : bool
        Whether the last stop may charge just to what the rest needs plus the reserve (:func:`final_soc`), not only
        to a grid SoC.

    Returns
    -------
    StopPlan
    """
    st = sorted(stations, key=lambda s: s.position_m)
    grid = tuple(departure_socs) if departure_socs is not None else table.departure_socs
    per_m = energy_J_at(length_m) / length_m if detour_J_per_m is None else detour_J_per_m
    pack = as_pack(pack)
    temps = [arrival_temp_K(s) for s in st]
    heat = [heating_J(s) if heating_J else 0.0 for s in st]
    # best[(i, d)]: least cost to leave station i with SoC grid[d]; came[(i, d)]: the state before, the arrival SoC
    # and the charge's time. The start is the state (None, None), left with start_soc.
    best: dict = {}
    came: dict = {}

    def arrive(soc: float, frm: float, back_J: float, j: int) -> float:
        return pack.after(soc, back_J + energy_J_at(st[j].position_m) - energy_J_at(frm) + half_detour_J(st[j], per_m)
                          + heat[j])

    def leave_from(i: int | None) -> tuple[float, float]:   # position, and the energy of the way back to the road
        return (0.0, 0.0) if i is None else (st[i].position_m, half_detour_J(st[i], per_m))

    start = ((None, None), start_soc, 0.0)
    last = (math.inf, None)   # the best plan whose last stop charges just enough: (cost, (key, stop))
    for j in range(len(st)):
        need = final_soc(st[j], length_m, energy_J_at, pack, per_m, reserve)
        for key, soc, cost in [start] + [(k, grid[k[1]], c) for k, c in best.items() if k[0] < j]:
            frm, back = leave_from(key[0])
            a = arrive(soc, frm, back, j)
            if a < reserve - 1e-12:
                continue
            for d, dep in enumerate(grid):
                if dep <= a:
                    continue
                t = table.charge_s(st[j].power_kW, temps[j], a, dep)
                total = cost + t + st[j].detour_m / DETOUR_SPEED_MPS + stop_penalty_s
                if total < best.get((j, d), math.inf):
                    best[(j, d)], came[(j, d)] = total, (key, a, t)
            if last_to_need and a < need <= grid[-1]:
                t = table.charge_s(st[j].power_kW, temps[j], a, need)
                total = cost + t + st[j].detour_m / DETOUR_SPEED_MPS + stop_penalty_s
                if total < last[0]:
                    last = (total, (key, Stop(st[j], a, need, t)))
    plan, least = StopPlan(), math.inf
    finals = [start] + [(k, grid[k[1]], c) for k, c in best.items()]
    for key, soc, cost in finals:
        frm, back = leave_from(key[0])
        a = pack.after(soc, back + energy_J_at(length_m) - energy_J_at(frm))
        if a >= reserve - 1e-12 and cost < least:
            least, plan = cost, _unwind(st, grid, came, key, a)
    if last[0] < least:
        key, stop = last[1]
        before = _unwind(st, grid, came, key, math.nan)
        plan = _plan_of(before.stops + [stop], reserve)
    return plan


def final_soc(station: Station, length_m: float, energy_J_at: Callable[[float], float], pack, per_m: float,
              reserve: float) -> float:
    """The SoC to leave `station` with to reach the destination at `reserve`: what the next leg needs (and the way
    back to the road) on top of the reserve."""
    used = half_detour_J(station, per_m) + energy_J_at(length_m) - energy_J_at(station.position_m)
    return as_pack(pack).before(reserve, used)


def _unwind(st, grid, came, key, arrival_soc) -> StopPlan:
    stops = []
    while key[0] is not None:
        prev, a, t = came[key]
        stops.append(Stop(st[key[0]], a, grid[key[1]], t))
        key = prev
    stops.reverse()
    return _plan_of(stops, arrival_soc)


def _plan_of(stops: list[Stop], arrival_soc: float) -> StopPlan:
    return StopPlan(stops, sum(s.charge_s for s in stops), sum(s.station.detour_m for s in stops) / DETOUR_SPEED_MPS,
                    arrival_soc, True)


def brute_force_stops(stations: list[Station], length_m: float, energy_J_at, pack, start_soc: float,
                      table: ChargeTable, arrival_temp_K, reserve: float = DEFAULT_RESERVE, departure_socs=None,
                      detour_J_per_m: float | None = None, heating_J=None) -> StopPlan:
    """:func:`plan_stops` by trying every subset of the stations, in order, with every departure SoC of the grid at
    each, and at the last one also the SoC the rest needs (:func:`final_soc`), for tests: a depth-first search that
    merges no states (where the DP keeps one per station and SoC). It sets a subset aside only where no completion
    can be faster than the best plan found so far: a prefix already below the reserve (and every subset that goes on
    from it), one whose stop time plus the least time to charge the energy the rest still needs (at the table's
    fastest rate per unit of SoC, that energy at the SoC that holds most per unit) is no faster, and stops added
    after the destination is in reach (they cost time).
    """
    st = sorted(stations, key=lambda s: s.position_m)
    grid = tuple(departure_socs) if departure_socs is not None else table.departure_socs
    per_m = energy_J_at(length_m) / length_m if detour_J_per_m is None else detour_J_per_m
    # (the table holds its lowest arrival SoC below it: a bound only where arrivals keep above that node)
    fastest = table.fastest_s_per_soc() if reserve >= table.arrival_socs[0] else 0.0
    heat = [heating_J(s) if heating_J else 0.0 for s in st]
    pack = as_pack(pack)
    needs = [final_soc(s, length_m, energy_J_at, pack, per_m, reserve) for s in st]
    best = [math.inf, []]

    def search(i: int, soc: float, pos: float, cost: float, stops: list) -> None:
        # soc: as left at pos, before the way back to the road from a station (`back`)
        back = half_detour_J(st[i], per_m) if i >= 0 else 0.0
        if pack.after(soc, back + energy_J_at(length_m) - energy_J_at(pos)) >= reserve - 1e-12:   # in reach
            if cost < best[0]:
                best[:] = [cost, stops]
            return
        for j in range(i + 1, len(st)):
            s = st[j]
            road_J = back + energy_J_at(s.position_m) - energy_J_at(pos)
            if pack.after(soc, road_J) < reserve - 1e-12:
                break   # this and every later station beyond reach
            a = pack.after(soc, road_J + half_detour_J(s, per_m) + heat[j])
            if a < reserve - 1e-12:
                continue
            need = needs[j]
            for dep in grid + ((need,) if need <= grid[-1] and need not in grid else ()):
                if dep <= a:
                    continue
                t = table.charge_s(s.power_kW, arrival_temp_K(s), a, dep)
                c = cost + t + s.detour_m / DETOUR_SPEED_MPS
                if c + max(0.0, pack.least_soc(need, dep)) * fastest >= best[0]:
                    continue
                stop = Stop(s, a, dep, t)
                if dep == need and dep not in grid:   # the rest's need: the last stop
                    if c < best[0]:
                        best[:] = [c, stops + [stop]]
                    continue
                search(j, dep, s.position_m, c, stops + [stop])

    search(-1, start_soc, 0.0, 0.0, [])
    if not math.isfinite(best[0]):
        return StopPlan()
    stops = best[1]
    if not stops:
        return _plan_of(stops, pack.after(start_soc, energy_J_at(length_m)))
    last = stops[-1].station
    return _plan_of(stops, pack.after(stops[-1].departure_soc, half_detour_J(last, per_m) + energy_J_at(length_m)
                                      - energy_J_at(last.position_m)))
