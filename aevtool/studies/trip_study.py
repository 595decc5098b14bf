"""``aevtool trip`` and ``aev.trip``: each strategy's trip of several charging stops (:mod:`.trip`) along a cached
route, and its report: its files, its headline, its stops and its figure (docs/output-contract.md, "trip")."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ..params import Params
from .trip import (
    DEFAULT_AMBIENT_K,
    DEFAULT_ROUTE,
    DEFAULT_START_SOC,
    DEFAULT_TIME_VALUE_KW,
    DRIFT_SOC,
    POWER_CLASSES_KW,
    TRIP_STRATEGIES,
    TripResult,
    drive_trip,
    route_stations,
    trip_charge_table,
)
from .trip_plan import DEFAULT_RESERVE

TRIP_SCHEMA = 1   # trip.json of `aevtool trip` (docs/output-contract.md)
LEG_COLUMNS = ["strategy", "leg", "start_km", "end_km", "stop", "power_kW", "drive_s", "arrival_soc",
               "arrival_coldest_K", "charge_s", "departure_soc", "grid_kWh", "pack_kWh", "replanned"]


@dataclass
class TripStudy:
    """The strategies' trips on one route (``aevtool trip``, ``aev.trip``).

    Attributes
    ----------
    trips : dict
        Strategy name -> TripResult.
    info : dict
        The trip's route, preset, ambient (K), start SoC, reserve, value of time (kW) and the route's note.
    """

    trips: dict
    info: dict

    def legs(self) -> pd.DataFrame:
        """One row per leg and strategy (LEG_COLUMNS; times in s, energies in kWh)."""
        rows = []
        for name, t in self.trips.items():
            for k, leg in enumerate(t.legs):
                rows.append({"strategy": name, "leg": k, "start_km": leg.start_m / 1e3, "end_km": leg.end_m / 1e3,
                             "stop": leg.stop.name if leg.stop else "", "power_kW": leg.stop.power_kW if leg.stop else np.nan,
                             "drive_s": leg.drive_s, "arrival_soc": leg.arrival_soc,
                             "arrival_coldest_K": leg.arrival_coldest_K, "charge_s": leg.charge_s,
                             "departure_soc": leg.departure_soc, "grid_kWh": leg.grid_J / 3.6e6,
                             "pack_kWh": leg.pack_J / 3.6e6, "replanned": leg.replanned})
        return pd.DataFrame(rows, columns=LEG_COLUMNS)

    def summary(self) -> dict:
        """``trip.json``: the schema, the trip's settings and each strategy's totals."""
        from ..fileio import jsonable

        return jsonable({"schema": TRIP_SCHEMA, "command": "trip", **self.info,
                         "strategies": {n: t.totals for n, t in self.trips.items()}, "headline": headline(self)})

    def write(self, out: str | Path) -> list:
        """Write ``trip.json``, ``legs.csv``, ``timeseries.csv``, ``report.md`` and ``figures/trip.png`` into `out`;
        returns the files written.

        Parameters
        ----------
        out : str or Path
            The output folder (created if missing).
        """
        import json

        from ..fileio import atomic_write, atomic_write_text, clear_previous_outputs, record_outputs
        from ..plotting import figure_saver

        stage = clear_previous_outputs(Path(out))
        ts = pd.concat([t.timeseries.assign(strategy=n) for n, t in self.trips.items()], ignore_index=True)
        written = [stage / "trip.json", stage / "legs.csv", stage / "timeseries.csv", stage / "report.md",
                   stage / "figures" / "trip.png"]
        atomic_write_text(written[0], json.dumps(self.summary(), indent=2) + "\n")
        atomic_write(written[1], lambda p: self.legs().to_csv(p, index=False, float_format="%.6g"))
        atomic_write(written[2], lambda p: ts.to_csv(p, index=False, float_format="%.7g"))
        atomic_write_text(written[3], report_text(self))
        atomic_write(written[4], figure_saver(trip_figure(self)))
        record_outputs(stage, written)
        return [Path(out) / p.relative_to(stage) for p in written]


def headline(study: TripStudy) -> list[str]:
    """What a reader takes away, from the run: each strategy's door-to-door time and stops, and what the MPC's joint
    plan saves against planner + nav-preheat."""
    t = {n: r.totals for n, r in study.trips.items()}
    lines = [f"{n}: {v['door_to_door_s'] / 60:.1f} min door to door ({v['driving_s'] / 60:.1f} driving, "
             f"{v['charging_s'] / 60:.1f} charging, {v['detour_s'] / 60:.1f} on detours) with {v['stops']} stop(s); "
             f"{v['pack_J'] / 3.6e6:.2f} kWh from the pack, {v['grid_J'] / 3.6e6:.2f} kWh from the grid; lowest arrival "
             f"SoC {v['lowest_arrival_soc']:.3f}" for n, v in t.items()]
    if "mpc" in t and "nav-preheat" in t:
        from .comparison import duration_difference

        dt = t["nav-preheat"]["door_to_door_s"] - t["mpc"]["door_to_door_s"]
        de = (t["nav-preheat"]["pack_J"] - t["mpc"]["pack_J"]) / 3.6e6
        lines.insert(0, "The MPC's joint plan arrives " + duration_difference(dt, "earlier", "LATER", "planner + nav-preheat")
                     + f", on {abs(de):.2f} kWh {'less' if de >= 0 else 'more'} from the pack: "
                     f"{(t['mpc']['charging_s'] - t['nav-preheat']['charging_s']) / 60:+.1f} min charging, "
                     f"{(t['mpc']['detour_s'] - t['nav-preheat']['detour_s']) / 60:+.1f} min on detours and "
                     f"{(t['mpc']['driving_s'] - t['nav-preheat']['driving_s']) / 60:+.1f} min driving against it, "
                     f"{t['mpc']['stops']} stops against {t['nav-preheat']['stops']}, the coldest cell on arrival at "
                     f"them {_stop_temps(study.trips['mpc'])} against {_stop_temps(study.trips['nav-preheat'])}.")
    return lines


def _stop_temps(trip: TripResult) -> str:
    """The coldest cell's range on arrival at a trip's stops, C."""
    t = [leg.arrival_coldest_K - 273.15 for leg in trip.legs if leg.stop]
    if not t:
        return "(no stop)"
    return f"{min(t):.1f} C" if len(t) == 1 else f"{min(t):.1f} to {max(t):.1f} C"


def report_text(study: TripStudy) -> str:
    i = study.info
    out = [f"# aevtool trip: {i['route']} ({i['preset']} preset)", "",
           f"{i['length_km']:.0f} km from SoC {i['start_soc']:g} at {i['ambient_K']:.2f} K "
           f"({i['ambient_K'] - 273.15:.1f} C), {len(i['chargers'])} DC chargers; arrival reserve {i['reserve']:.0%}; "
           f"the MPC's value of time {i['time_value_kW']:g} kWh per hour at a charger.", ""]
    if i.get("route_note"):
        out += [f"Route: APPROXIMATION: {i['route_note']}", ""]
    out += ["## Headline", ""] + [f"- {line}" for line in headline(study)] + ["", "## Stops", ""]
    for n, r in study.trips.items():
        stops = [f"{leg.stop.name} (km {leg.end_m / 1e3:.0f}, {leg.stop.power_kW:g} kW): SoC {leg.arrival_soc:.2f} -> "
                 f"{leg.departure_soc:.2f} in {leg.charge_s / 60:.1f} min, coldest cell {leg.arrival_coldest_K:.1f} K"
                 for leg in r.legs if leg.stop]
        again = [f"km {leg.end_m / 1e3:.1f}" for leg in r.legs if leg.replanned]
        out += [f"- **{n}**: " + ("; ".join(stops) if stops else "no stop")
                + (f"; planned again on the way at {', '.join(again)} (the SoC met strayed {DRIFT_SOC:g} from the plan's)"
                   if again else "") + "".join(f"; **{note}**" for note in r.notes)]
    out += ["", "Planner: dynamic programming over the chargers and the departure SoCs (docs/trip.md), planned again "
            "at every charger from the SoC and temperature met there, and on the way wherever the SoC met strays more "
            f"than {DRIFT_SOC:g} from the plan's; a charger is read at its power class "
            f"({', '.join(f'{c:g}' for c in POWER_CLASSES_KW)} kW) for planning and charged at its own power.",
            "", "![trip](figures/trip.png)", ""]
    return "\n".join(out)


def trip_figure(study: TripStudy):
    from .comparison import strategy_colour

    def draw(figs):
        fig, axes = figs.subplots(3, 1, figsize=(9, 8), sharex=True)
        for n, r in study.trips.items():
            ts, c = r.timeseries, strategy_colour(n if n != "fewest-stops" else "charger-heat")
            style = "--" if n == "fewest-stops" else "-"
            x = ts["position_m"] / 1e3
            axes[0].plot(x, ts["soc"], style, color=c, label=n)
            axes[1].plot(x, ts["battery_coldest_temp_K"] - 273.15, style, color=c)
            axes[2].plot(x, ts["cabin_temp_K"] - 273.15, style, color=c)
            for leg in r.legs:
                if leg.stop:
                    axes[0].plot([leg.end_m / 1e3], [leg.departure_soc], "^", color=c, ms=5)
        axes[0].axhline(study.info["reserve"], color="0.5", lw=0.8, ls=":", label="arrival reserve")
        for ch in study.info["chargers"]:
            for a in axes:
                a.axvline(ch / 1e3, color="0.85", lw=0.5, zorder=0)
        axes[0].set_ylabel("SoC")
        axes[1].set_ylabel("coldest cell, C")
        axes[2].set_ylabel("cabin air, C")
        axes[2].set_xlabel("distance, km (grey: the chargers; triangles: where each strategy left a charger)")
        axes[0].legend(fontsize=8, ncol=3)
        axes[0].set_title(f"{study.info['route']}: {study.info['length_km']:.0f} km at "
                          f"{study.info['ambient_K'] - 273.15:.1f} C, {study.info['preset']} preset")
        return fig

    return draw


def trip(params: Params, route: str = DEFAULT_ROUTE, strategies=TRIP_STRATEGIES, ambient_K: float = DEFAULT_AMBIENT_K,
         start_soc: float = DEFAULT_START_SOC, reserve: float = DEFAULT_RESERVE, time_value_kW: float = DEFAULT_TIME_VALUE_KW,
         routes_dir=None, progress=None) -> TripStudy:
    """``aev.trip``: each strategy's trip along a cached route with its chargers (``aevtool route chargers``).

    Parameters
    ----------
    params : Params
        Parameter set.
    route : str
        A route in the cache with chargers recorded (default the shipped ``i91-winter``).
    strategies : sequence of str
        Of ``TRIP_STRATEGIES``.
    ambient_K : float
        Ambient throughout, K (default Springfield, VT's normal low for early January).
    start_soc : float
        SoC at the start, in (reserve, battery.soc_max].
    reserve : float
        The least SoC on arrival at a charger and at the destination, in [0, 0.5].
    time_value_kW : float
        The MPC's value of time at a charger, kWh per hour, > 0.
    routes_dir : path, optional
        The route cache (default ./routes, else the repository's).
    progress : callable, optional
        ``progress(text)`` as each strategy starts.
    """
    from ..route.store import default_routes_dir, read_route
    from ..sim.scenario import AMBIENT_RANGE_K

    for name in strategies:
        if name not in TRIP_STRATEGIES:
            raise ValueError(f"--strategies: {name!r} is not one of {', '.join(TRIP_STRATEGIES)}")
    if not 0.0 <= reserve <= 0.5:
        raise ValueError(f"--reserve {reserve:g}: give 0 to 0.5")
    if not reserve < start_soc <= params.battery.soc_max:
        raise ValueError(f"--soc {start_soc:g}: give a SoC above the reserve {reserve:g} and at most "
                         f"{params.battery.soc_max:g} (battery.soc_max)")
    lo, hi = AMBIENT_RANGE_K
    if not lo <= ambient_K <= hi:
        raise ValueError(f"--ambient {ambient_K:g} K is outside [{lo:g}, {hi:g}] K")
    if not time_value_kW > 0:
        raise ValueError(f"--time-value {time_value_kW:g}: give a value of time > 0 (kWh per hour)")
    df, meta = read_route(default_routes_dir(routes_dir, route), route)
    stations = route_stations(meta)
    if not stations:
        raise ValueError(f"route {route!r} has no chargers of known power recorded: run `aevtool route chargers {route}`")
    table = trip_charge_table(params, stations, ambient_K)
    trips = {}
    for name in strategies:
        if progress:
            progress(name)
        trips[name] = drive_trip(params, df, stations, name, ambient_K, start_soc, reserve, time_value_kW, table)
    info = {"route": route, "preset": params.preset, "length_km": float(df["distance_m"].iloc[-1]) / 1e3,
            "ambient_K": ambient_K, "start_soc": start_soc, "reserve": reserve, "time_value_kW": time_value_kW,
            "route_note": meta.get("note", "") if meta.get("approximation") else "",
            "chargers": [s.position_m for s in stations]}
    return TripStudy(trips, info)
