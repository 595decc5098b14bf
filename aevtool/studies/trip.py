"""A trip of several charging stops, driven leg by leg: the stops planned (:mod:`.trip_plan`), each leg driven by a
strategy with the next planned charger as its destination, the charge there simulated by the charging model, and
the stops planned again from every charger with the SoC and the consumption actually met.

The planner's consumption is the cells' energy per metre of the legs driven so far without the pack heater's share
(before the first leg, of a 40 km run of charger-heat from the start): the heat a strategy spends for a charger on
the way is counted by the planner itself (the heater's full power over the rule's lead time). The SoC a joule takes
is the cells' own (:class:`.trip_plan.PackEnergy`: more at a low SoC, whose OCV is lower). Its charge times are the
charging model's, tabulated once per trip (:func:`.trip_plan.charge_table`) at the coldest-cell temperature the
strategy arrives with: what the heater can reach on the way for a strategy that heats the pack for the charger, the
pack's temperature as it is for one that does not. A leg is planned again on the way where the SoC met strays from
the plan's (:meth:`LegPlan.strays`). A leg's deadline is its time at the speed limits times the case studies' slack; each
leg after a stop starts at the speed limit (the on-ramp is in the detour's time).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
import pandas as pd

from ..params import Params
from .trip_plan import (
    DEFAULT_RESERVE,
    DETOUR_SPEED_MPS,
    PackEnergy,
    Station,
    StopPlan,
    charge_table,
    final_soc,
    half_detour_J,
    plan_stops,
)

TRIP_STRATEGIES = ("mpc", "nav-preheat", "charger-heat", "fewest-stops")
PREHEATING = ("mpc", "nav-preheat")          # strategies whose planner assumes a pack heated for the charger
FEWEST_STOPS_SOC = 0.8                      # "fewest stops": charge to 80 % every time
PLAN_DEPARTURES = (0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)
PLAN_ARRIVALS = (0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8)
FIRST_ESTIMATE_M = 40e3   # the consumption's first estimate: this much of the route (the cabin's warm-up is its first 5 min)
FEWEST_STOPS_PENALTY_S = 1e7
DRIFT_SOC = 0.02        # a leg is planned again on the way where the SoC met strays this far from the plan's
DRIFT_END_M = 5e3       # ... more than 5 km from either end
DRIFT_REASON = "the SoC strayed from the plan's: planned again"
POWER_CLASSES_KW = (50.0, 100.0, 150.0, 250.0, 350.0)   # the planner reads a charger at the class below its power
# the defaults of aev.trip (the command line's copies are held equal by tests/test_trip.py)
DEFAULT_ROUTE = "i91-winter"
DEFAULT_AMBIENT_K = 262.55     # Springfield, VT's 1991-2020 normal low for 5 January, 13 F (routes/sources/i91/climate.md)
DEFAULT_START_SOC = 0.5
# kWh of pack energy per hour at a charger: door to door, a kWh from the pack is worth 3.6 s, a tenth or less of
# the time to charge it back at these chargers, so the MPC minimises the time at the charger and spends energy
# only where that buys time (case study 3's 55 kWh/h trades time for energy: docs/trip.md)
DEFAULT_TIME_VALUE_KW = 1000.0


@dataclass
class Leg:
    """One leg: where it starts and ends (m), the stop at its end (None at the destination), and what it took."""

    start_m: float
    end_m: float
    stop: object
    drive_s: float
    pack_J: float
    arrival_soc: float
    arrival_coldest_K: float
    charge_s: float = 0.0
    grid_J: float = 0.0
    departure_soc: float = math.nan
    replanned: bool = False     # ended on the way, where the SoC met strayed from the plan's (no stop)
    planned_soc: float = math.nan   # the plan's SoC at the leg's end (on arrival, or where it was planned again)


@dataclass
class TripResult:
    """A strategy's trip: its legs, its totals and its time series (SoC, coldest cell, cabin against distance).

    Attributes
    ----------
    strategy : str
        The strategy that drove it.
    legs : list of Leg
        In the order driven.
    timeseries : pandas.DataFrame
        ``trip_time_s``, ``position_m``, ``soc``, ``battery_coldest_temp_K``, ``cabin_temp_K``, ``charging``.
    notes : list of str
        What the trip had to give up (a reserve no plan could keep after a drift).
    """

    strategy: str
    legs: list[Leg]
    timeseries: pd.DataFrame
    notes: list[str] = field(default_factory=list)

    @property
    def totals(self) -> dict:
        """Door-to-door, driving, charging and detour time (s), pack and grid energy (J), stops and the lowest SoC
        on arrival at a charger or the destination."""
        detour = sum(leg.stop.detour_m for leg in self.legs if leg.stop is not None) / DETOUR_SPEED_MPS
        drive = sum(leg.drive_s for leg in self.legs)
        charge = sum(leg.charge_s for leg in self.legs)
        return {"door_to_door_s": drive + charge + detour, "driving_s": drive, "charging_s": charge, "detour_s": detour,
                "pack_J": sum(leg.pack_J for leg in self.legs), "grid_J": sum(leg.grid_J for leg in self.legs),
                "stops": sum(leg.stop is not None for leg in self.legs),
                "lowest_arrival_soc": min(leg.arrival_soc for leg in self.legs if not leg.replanned)}


def _leg_scenario(route: pd.DataFrame, state, end_m: float, ambient_K: float, first: bool, index: int):
    from ..models.profiles import Tabulated
    from ..sim.scenario import Scenario
    from .case_studies import DEADLINE_SLACK, legal_time_s

    x, limit = route["distance_m"].to_numpy(float), route["speed_limit_mps"].to_numpy(float)
    legal = legal_time_s(x, limit)
    deadline = float((np.interp(end_m, x, legal) - np.interp(state.position_m, x, legal)) * DEADLINE_SLACK)
    return Scenario(name=f"trip-leg-{index}", command="trip", grade=Tabulated(x, route["grade"].to_numpy(float)),
                    ambient_K=ambient_K, initial=state, destination_m=float(end_m), deadline_s=deadline,
                    battery_window_K=None, warmup_s=300.0 if first else 0.0, speed_min_mps=0.8 * float(limit.min()),
                    speed_max_mps=float(limit.max()), speed_limit_mps=Tabulated(x, limit), max_time_s=1.5 * deadline + 600,
                    charge_on_arrival=False)   # the trip charges at the SoC it chooses on arrival


def drive_trip(params: Params, route: pd.DataFrame, stations: list[Station], strategy: str, ambient_K: float,
               start_soc: float, reserve: float = DEFAULT_RESERVE, time_value_kW: float = DEFAULT_TIME_VALUE_KW,
               table=None) -> TripResult:
    """Drive a trip with one strategy, planning the stops again from every charger (module docstring).

    Parameters
    ----------
    params : Params
        Parameter set.
    route : pandas.DataFrame
        The route's points (``distance_m``, ``grade``, ``speed_limit_mps``).
    stations : list of Station
        The chargers along it.
    strategy : str
        One of ``TRIP_STRATEGIES``: ``mpc`` (with a value of time `time_value_kW` at each charger), ``nav-preheat``
        and ``charger-heat`` (the car's rules, on the same planner), ``fewest-stops`` (charger-heat, to 80 % at each
        stop, as few stops as the reserve allows).
    ambient_K : float
        Ambient throughout, K.
    start_soc : float
        SoC at the start (the pack and cabin soaked at ambient).
    reserve : float
        The least SoC on arrival at a charger and at the destination.
    time_value_kW : float
        The MPC's value of time at a charger, kWh per hour.
    table : ChargeTable, optional
        The charge times (default: tabulated here for the stations' powers).
    """
    from ..control.registry import make_strategy
    from ..sim.charge import charge
    from ..sim.plant import initial_state
    from ..sim.simulate import final_state, simulate

    if strategy not in TRIP_STRATEGIES:
        raise ValueError(f"trip strategy {strategy!r}: choose one of {', '.join(TRIP_STRATEGIES)}")
    length = float(route["distance_m"].iloc[-1])
    departures = (FEWEST_STOPS_SOC,) if strategy == "fewest-stops" else PLAN_DEPARTURES
    if table is None:
        table = trip_charge_table(params, stations, ambient_K)
    drive_name = "charger-heat" if strategy == "fewest-stops" else strategy
    limit0 = float(route["speed_limit_mps"].iloc[0])
    state = initial_state(limit0, start_soc, ambient_K, ambient_K)
    first = simulate(params, _leg_scenario(route, state, min(FIRST_ESTIMATE_M, length), ambient_K, True, 0),
                     make_strategy("charger-heat"))
    per_m = consumption_J(first.summary) / min(FIRST_ESTIMATE_M, length)
    pack = PackEnergy.of_battery(params.battery)
    legs, rows, notes, elapsed, driven_J, driven_m = [], [], [], 0.0, 0.0, 0.0
    while state.position_m < length - 1.0:
        here = state.position_m
        ahead = [replace(s, position_m=s.position_m - here) for s in stations if s.position_m > here + 1.0]
        plan = _plan(params, strategy, ahead, length - here, per_m, pack, state, table, reserve, departures)
        if not plan.feasible and legs:   # on the way: the reserve given up rather than the trip
            plan = _plan(params, strategy, ahead, length - here, per_m, pack, state, table, 0.0, departures)
            if plan.feasible:
                notes.append(f"from km {here / 1e3:.1f} at SoC {state.soc:.3f} no plan kept the {reserve:.0%} reserve: "
                             f"planned to arrive below it")
        if not plan.feasible:
            raise ValueError(f"trip, {strategy}: from km {here / 1e3:.1f} at SoC {state.soc:.3f} no plan keeps the "
                             f"{reserve:.0%} reserve (the chargers ahead are too far apart, or the start SoC too low)")
        stop = plan.stops[0] if plan.stops else None
        end = here + stop.station.position_m if stop else length
        leg_params = params
        if stop:
            leg_params = params.replace(charging={"charger_power_W": stop.station.power_kW * 1e3,
                                                  "target_soc": stop.departure_soc})
        if strategy == "mpc":   # its SoC floor the trip's reserve; the time at the next charger priced, none at the end
            floor = {"soc_margin": max(params.mpc.soc_margin, reserve - params.battery.soc_min)}
            leg_params = leg_params.replace(mpc={**floor, "time_value_kW": time_value_kW} if stop else floor)
        # the car's rule heats for a charger set as the navigation's destination: the trip's end is none
        name = drive_name if stop or strategy != "nav-preheat" else "charger-heat"
        planned = stop.arrival_soc if stop else plan.arrival_soc
        leg_plan = LegPlan(here, end, state.soc, planned, per_m, pack, max(state.speed_mps, 1.0))

        def strayed(st, leg_plan=leg_plan) -> str | None:
            return DRIFT_REASON if leg_plan.strays(st.position_m, st.soc) else None

        run = simulate(leg_params, _leg_scenario(route, replace(state, time_s=0.0), end, ambient_K, not legs, len(legs)),
                       make_strategy(name), stop_when=strayed)
        ts, arrived, s = run.timeseries, final_state(run), run.summary
        drift = s["end_reason"] == DRIFT_REASON   # the SoC met strayed from the plan's on the way: planned again here
        planned_at = float(leg_plan.soc_at(arrived.position_m)) if drift else planned
        if drift:
            stop, end = None, arrived.position_m
        rows.append(pd.DataFrame({"trip_time_s": elapsed + ts["time_s"], "position_m": ts["position_m"],
                                  "soc": ts["soc"], "battery_coldest_temp_K": ts["battery_coldest_temp_K"],
                                  "cabin_temp_K": ts["cabin_temp_K"], "charging": False}))
        driven_J, driven_m = driven_J + consumption_J(s), driven_m + (end - state.position_m)
        per_m = driven_J / driven_m
        leg = Leg(here, end, stop.station if stop else None, float(s["arrival_time_s"] if not drift else arrived.time_s),
                  s["energy_J"]["total"], arrived.soc, arrived.coldest_cell_temp_K, replanned=drift, planned_soc=planned_at)
        elapsed += leg.drive_s
        state = arrived
        if stop:   # planned again on arrival: the SoC to leave with, from the SoC and temperature met here
            at = arrived.position_m   # the leg's last step ends just past the charger
            later = [replace(x, position_m=x.position_m - at) for x in stations if x.position_m > at + 1.0]
            target = _departure_soc(params, strategy, stop.station, later, length - at, per_m, pack, arrived, table,
                                    reserve, departures)
            ch = charge(leg_params, arrived, ambient_K, target_soc=target, charger_W=stop.station.power_kW * 1e3)
            leg.charge_s, leg.grid_J, leg.departure_soc = ch.summary["duration_s"], ch.summary["grid_energy_J"], ch.final_state.soc
            cts = ch.timeseries
            elapsed += stop.station.detour_m / DETOUR_SPEED_MPS
            rows.append(pd.DataFrame({"trip_time_s": elapsed + cts["time_s"], "position_m": at, "soc": cts["soc"],
                                      "battery_coldest_temp_K": cts["battery_coldest_temp_K"],
                                      "cabin_temp_K": cts["cabin_temp_K"], "charging": True}))
            elapsed += leg.charge_s
            state = replace(ch.final_state, speed_mps=float(np.interp(at, route["distance_m"], route["speed_limit_mps"])),
                            position_m=at)
        legs.append(leg)
    return TripResult(strategy, legs, pd.concat(rows, ignore_index=True), notes)


@dataclass(frozen=True)
class LegPlan:
    """The plan's SoC along a leg: falling at the planner's consumption from the start, and by what else the plan
    foresaw before its SoC on arrival (a pre-heating's heat, the detour) over the rule's lead time before the end.

    Attributes
    ----------
    start_m, end_m : float
        Where the leg starts and where the plan ends it, m.
    start_soc, planned_soc : float
        The SoC at the start and the plan's on arrival.
    per_m : float
        The planner's consumption, J/m.
    pack : PackEnergy
        The SoC the cells' energy takes.
    speed_mps : float
        The speed the lead time is read at, m/s.
    """

    start_m: float
    end_m: float
    start_soc: float
    planned_soc: float
    per_m: float
    pack: PackEnergy
    speed_mps: float

    @cached_property
    def _foreseen(self) -> tuple[float, float]:
        """What the plan foresaw beyond driving (SoC), and the distance before the end it is spent over (m)."""
        from ..control.baselines import NAV_PREHEAT_LEAD_S

        extra = self.pack.after(self.start_soc, self.per_m * (self.end_m - self.start_m)) - self.planned_soc
        return extra, max(min(NAV_PREHEAT_LEAD_S * self.speed_mps, self.end_m - self.start_m), 1.0)

    def soc_at(self, x_m):
        """The plan's SoC at positions `x_m` (m; a scalar or an array)."""
        extra, lead_m = self._foreseen
        x = np.asarray(x_m, float)
        driving = self.pack.after(self.start_soc, self.per_m * (x - self.start_m))
        return driving - extra * np.minimum(np.maximum((x - (self.end_m - lead_m)) / lead_m, 0.0), 1.0)

    def strays(self, x_m, soc):
        """Whether the SoC met (`soc` at `x_m`, m; scalars or arrays) is more than DRIFT_SOC from the plan's, more
        than DRIFT_END_M from either end of the leg."""
        x = np.asarray(x_m, float)
        inside = (x > self.start_m + DRIFT_END_M) & (x < self.end_m - DRIFT_END_M)
        if not inside.any():
            return inside
        return inside & (np.abs(np.asarray(soc, float) - self.soc_at(x)) > DRIFT_SOC)


def consumption_J(summary: dict) -> float:
    """What the planner counts as a run's consumption: the cells' (chemical) energy but the pack heater's share of
    it, J; the planner adds the heat a strategy that heats for the charger spends on the way itself."""
    e = summary["energy_J"]
    return e["chemical"] * (1.0 - e["heater"] / e["total"]) if e["total"] > 0 else e["chemical"]


def _plan(params: Params, strategy: str, ahead: list[Station], length_m: float, per_m: float, pack: PackEnergy, state,
          table, reserve: float, departures, unheated: bool = True) -> StopPlan:
    """The stops ahead for a strategy: planned with the pack heated on the way (nav-preheat: full heater power for
    the rule's lead time, or the time to get there if shorter, up to the pre-heating target, at the SoC that heat
    costs), as it is now (charger-heat, fewest-stops), or the faster of the two (the MPC, which decides its heating
    itself). Where no plan with the rule's heat keeps the reserve, nav-preheat is planned without it if `unheated`
    (the rule heats all the same: its arrivals say what that costs)."""
    from ..models.pack_thermal import PackNetwork

    from ..control.baselines import NAV_PREHEAT_LEAD_S
    from ..models.battery import Battery

    coldest = state.coldest_cell_temp_K
    target = float(params.charging.preheat_to_K)
    capacity_JpK = sum(PackNetwork.from_params(params.battery).heat_capacity_JpK)
    bat = Battery(params.battery)
    heater_W = float(bat.heater_max_power_W(bat.pack_ocv_V(state.soc)))
    speed = max(state.speed_mps, 1.0)

    def heated_K(s: Station) -> float:
        """The coldest cell on arrival, heated at full power for the rule's lead time or the time to get there,
        whichever is shorter (its losses left out: an upper bound), at most to the target."""
        return max(min(target, coldest + heater_W * lead_s(s) / capacity_JpK), coldest)

    def lead_s(s: Station) -> float:
        return min(NAV_PREHEAT_LEAD_S, s.position_m / speed)

    def heating_J(s: Station) -> float:
        """What the heater draws on the way: full power over the lead time (an upper bound: the pack's losses to a
        cold ambient are in it, and the rule's lower power once the target is held is not)."""
        return heater_W * lead_s(s) if heated_K(s) > coldest else 0.0

    view = [replace(s, power_kW=power_class_kW(s.power_kW)) for s in ahead]
    penalty = FEWEST_STOPS_PENALTY_S if strategy == "fewest-stops" else 0.0
    energy = lambda x, r=per_m: r * x   # noqa: E731
    plans = []
    if strategy in PREHEATING:
        plans.append(plan_stops(view, length_m, energy, pack, state.soc, table, heated_K, reserve, departures, per_m,
                                penalty, heating_J=heating_J, last_to_need=not penalty))
    if strategy != "nav-preheat" or (unheated and not plans[0].feasible):   # the rule heats anyway: without its heat if need be
        plans.append(plan_stops(view, length_m, energy, pack, state.soc, table, lambda s: coldest, reserve,
                                departures, per_m, penalty, last_to_need=not penalty))
    best = min(plans, key=lambda p: p.stop_time_s)
    real = {id(v): a for v, a in zip(view, ahead)}   # the stations as they are (their own power) for the charge
    for stop in best.stops:
        stop.station = real[id(stop.station)]
    return best


def _departure_soc(params: Params, strategy: str, station: Station, later: list[Station], rest_m: float, per_m: float,
                   pack: PackEnergy, arrived, table, reserve: float, departures) -> float:
    """The SoC to leave a charger with, chosen on arrival: of the grid's SoCs, what the rest of the trip needs plus
    the reserve (:func:`.trip_plan.final_soc`), and what the best of those needs to reach its next stop at the reserve,
    the one whose charge here, at the SoC and coldest-cell temperature met, plus the best plan from here on takes
    least time (fewest-stops: 80 % every time, the fewest stops first)."""
    back_J = half_detour_J(station, per_m)
    power = power_class_kW(station.power_kW)
    fewest = strategy == "fewest-stops"
    best, best_cost, best_rest = None, math.inf, None

    def consider(dep: float, unheated: bool = False) -> None:
        nonlocal best, best_cost, best_rest
        if dep <= arrived.soc:
            return
        here = table.charge_s(power, arrived.coldest_cell_temp_K, arrived.soc, dep)
        rest = _plan(params, strategy, later, rest_m, per_m, pack, replace(arrived, soc=pack.after(dep, back_J)), table,
                     reserve, departures, unheated)
        if not rest.feasible:
            return
        cost = here + rest.stop_time_s + (FEWEST_STOPS_PENALTY_S * len(rest.stops) if fewest else 0.0)
        if cost < best_cost:
            best, best_cost, best_rest = dep, cost, rest

    for dep in departures:
        consider(dep)
    if best is None:   # no departure leaves room for the rule's heat: planned without it (it heats all the same)
        for dep in departures:
            consider(dep, unheated=True)
    if not fewest:
        need = final_soc(replace(station, position_m=0.0), rest_m, lambda x: per_m * x, pack, per_m, reserve)
        if need <= max(departures):
            consider(need)
        if best_rest is not None and best_rest.stops:   # the SoC on arrival at the next stop is linear in this one
            consider(best - (best_rest.stops[0].arrival_soc - reserve))
    if best is None:
        raise ValueError(f"trip, {strategy}: at {station.name} (SoC {arrived.soc:.3f}) no charge lets the rest of the "
                         f"trip keep the {reserve:.0%} reserve")
    return best


def power_class_kW(power_kW: float) -> float:
    """The planner's reading of a charger's power: the class of POWER_CLASSES_KW at or below it, kW."""
    below = [c for c in POWER_CLASSES_KW if c <= power_kW + 1e-9]
    return below[-1] if below else POWER_CLASSES_KW[0]


def trip_charge_table(params: Params, stations: list[Station], ambient_K: float):
    """The charging model's times for a trip: every power class among its stations, the coldest cell at ambient, 10 K above
    it and at the pre-heating target, every SoC of PLAN_ARRIVALS and PLAN_DEPARTURES (and FEWEST_STOPS_SOC)."""
    temps = sorted({float(ambient_K), float(ambient_K) + 10.0, float(params.charging.preheat_to_K)})
    powers = sorted({power_class_kW(s.power_kW) for s in stations})
    return charge_table(params, powers, temps, PLAN_ARRIVALS, tuple(sorted(set(PLAN_DEPARTURES) | {FEWEST_STOPS_SOC})),
                        ambient_K)


def route_stations(meta: dict) -> list[Station]:
    """The chargers a route's JSON records (``aevtool route chargers``) as planner stations; those of unknown power are
    left out."""
    found = (meta.get("chargers") or {}).get("stations") or []
    return [Station(c["name"] or c["id"], float(c["distance_along_m"]), float(c["power_kW"]), float(c["detour_m"]))
            for c in found if c.get("power_kW") is not None]
