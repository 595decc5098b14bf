"""The closed loop: a strategy commands the plant every dt over a scenario; the run is recorded in
the output contract's columns and summarised (``summary.json``)."""
from __future__ import annotations

import dataclasses
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pandas as pd

from ..models.battery import PowerLimitError
from ..models.vehicle import resistive_force_N
from ..params import Params
from ..units import J_PER_KWH
from .charge import CHARGE_COLUMNS, HOLD_MARGIN_K, charge
from .plant import Command, Plant, PlantState
from .scenario import DEADLINE_TOLERANCE_S, Scenario
from .strategy import Strategy, check_command


@dataclass
class SimResult:
    """One simulated run.

    Attributes
    ----------
    timeseries : pandas.DataFrame
        One row per step in the output contract's columns (docs/output-contract.md), SI units; the
        last row is the final state.
    summary : dict
        The ``summary.json`` contract: energies in J, arrival, readiness, comfort, notes, parameters.
    events : collections.Counter
        How many steps raised each plant event (e.g. ``heater_saturated``).
    predictions : pandas.DataFrame or None
        What the strategy expected at each step along its horizon, one row per step and node (the MPC's; None
        for a strategy that predicts nothing): written as ``predictions.parquet``.
    charge_timeseries : pandas.DataFrame or None
        The charge after arrival, a row per charge step (``sim.charge.CHARGE_COLUMNS``, time from the trip's start;
        None without a charge): written as ``charge_timeseries.csv``.
    """

    timeseries: pd.DataFrame
    summary: dict[str, Any]
    events: Counter = field(default_factory=Counter)
    predictions: pd.DataFrame | None = None
    charge_timeseries: pd.DataFrame | None = None

    def write(self, out_dir: str | Path, title: str | None = None, intro: str = "", extra: str = "",
              figures: dict | None = None) -> list[Path]:
        """Write ``timeseries.csv``, ``summary.json``, ``report.md``, ``figures/`` and, for a strategy that predicts,
        ``predictions.parquet``, for a run with a charge ``charge_timeseries.csv``, into `out_dir`.

        Parameters
        ----------
        out_dir : str or Path
            Output folder (created if missing); every file is written atomically.
        title : str, optional
            Report title (default: the scenario and strategy names).
        intro, extra : str
            Markdown before the summary table and after the figures.
        figures : dict, optional
            Figure name -> writer ``write(path)`` (default: the run's figures, drawn now).

        Returns
        -------
        list of Path
            The files written.
        """
        from .output import write_run
        from .report import run_figures, run_report

        title = title or f"{self.summary['scenario']['name']}: {self.summary['strategy']}"
        return write_run(Path(out_dir), self.timeseries, self.summary, run_report(title, self.summary, intro, extra),
                         figures if figures is not None else run_figures(self.timeseries, self.summary, self.predictions),
                         self.predictions, self.charge_timeseries)

    def plot(self, variables: list[str] | None = None, ax=None):
        """The run against time in minutes.

        Without arguments, one matplotlib Figure of speed and grade, battery, cabin and the powers (the report's
        figure). With `variables` (time-series columns, e.g. ``["battery_coldest_temp_K", "soc"]``), each on its own
        Axes of a new Figure, or all on `ax`. With `ax` alone, the battery and cabin temperatures on that Axes,
        labelled with the strategy, so that several runs share one plot.

        Parameters
        ----------
        variables : list of str, optional
            Columns of :attr:`timeseries` to draw.
        ax : matplotlib.axes.Axes, optional
            Where to draw.

        Returns
        -------
        matplotlib.figure.Figure or matplotlib.axes.Axes
        """
        from .report import overview_figure

        t, name = self.timeseries["time_s"] / 60.0, self.summary.get("strategy", "")
        if variables is not None:
            unknown = [v for v in variables if v not in self.timeseries.columns or v == "time_s"]
            if unknown or not variables:
                raise ValueError(f"plot(variables={list(variables)!r}): give columns of the time series, one or more "
                                 f"of {', '.join(c for c in self.timeseries.columns if c != 'time_s')}")
            if ax is not None:
                for v in variables:
                    ax.plot(t, self.timeseries[v], label=f"{name}: {v}")
                ax.set_xlabel("time [min]")
                ax.legend(fontsize=7)
                return ax
            from ..plotting import Figures

            fig, axes = Figures.subplots(len(variables), 1, figsize=(7, 1.8 * len(variables) + 1.0), sharex=True,
                                         squeeze=False, constrained_layout=True)
            for a, v in zip(axes[:, 0], variables):
                a.plot(t, self.timeseries[v], label=name)
                a.set_ylabel(v)
            axes[-1, 0].set_xlabel("time [min]")
            fig.suptitle(f"{(self.summary.get('scenario') or {}).get('name', '')}: {name}")
            return fig
        if ax is None:
            return overview_figure(self.timeseries, self.summary)
        line, = ax.plot(t, self.timeseries["battery_temp_K"], label=f"{name}: battery")
        ax.plot(t, self.timeseries["cabin_temp_K"], ls="--", color=line.get_color(), label=f"{name}: cabin")
        ax.set_xlabel("time [min]")
        ax.set_ylabel("temperature [K]")
        return ax

    def __repr__(self) -> str:
        s = self.summary
        where = "reached the charger" if s.get("reached") else ("did not reach the charger" if s.get("destination_m")
                                                                else "no destination")
        return (f"SimResult({s.get('strategy')!r} on {(s.get('scenario') or {}).get('name')!r}: {len(self.timeseries)} "
                f"rows, {where}, {s['energy_J']['total'] / J_PER_KWH:.3f} kWh from the pack, battery "
                f"{s['final_battery_temp_K']:.2f} K on arrival)")

    def _repr_html_(self) -> str:
        """The report's summary table, for a notebook."""
        import html

        from .report import summary_rows

        rows = "".join(f"<tr><th style='text-align:left'>{html.escape(k)}</th><td style='text-align:left'>"
                       f"{html.escape(v)}</td></tr>" for k, v in summary_rows(self.summary))
        return f"<table><caption>{html.escape(repr(self))}</caption>{rows}</table>"

    @classmethod
    def read(cls, folder: str | Path) -> "SimResult":
        """Load a run written by :meth:`write` (or by any simulating command) back: its time series and summary
        as written, and the plant's event counts from the summary's notes.

        Parameters
        ----------
        folder : str or Path
            The run's folder (holding timeseries.csv and summary.json).

        Returns
        -------
        SimResult
        """
        import json
        import re

        from ..fileio import require_files

        folder = require_files(folder, ("timeseries.csv", "summary.json"), "a run written by aevtool")
        summary = json.loads((folder / "summary.json").read_text())
        events = Counter({m.group(1): int(m.group(2)) for n in summary.get("notes", [])
                          if (m := re.fullmatch(r"([a-z_]+): (\d+) of \d+ steps", n))})
        predictions = pd.read_parquet(folder / "predictions.parquet") if (folder / "predictions.parquet").is_file() else None
        charged = pd.read_csv(folder / "charge_timeseries.csv") if (folder / "charge_timeseries.csv").is_file() else None
        return cls(pd.read_csv(folder / "timeseries.csv"), summary, events, predictions, charged)


class ForceRateLimit:
    """Driving comfort (``Scenario.force_rate_max_Nps``): each wheel-force command may differ from the one
    before by at most rate x dt; a command beyond is limited, and the step counted as
    ``force_rate_limited``. The vehicle is cruising when the trip starts: the first command is held
    to rate x dt from the road load at the initial speed and grade (:meth:`for_trip`).

    Parameters
    ----------
    rate_Nps : float or None
        Largest change per second, N/s (None: no limit).
    dt : float
        Control step, s.
    previous_N : float or None
        The force applied before the first command, N (None: the first command is free).
    """

    def __init__(self, rate_Nps: float | None, dt: float, previous_N: float | None = None):
        self.step_N = None if rate_Nps is None else rate_Nps * dt
        self.previous_N = previous_N

    @classmethod
    def for_trip(cls, params: Params, scenario: Scenario, dt: float) -> "ForceRateLimit":
        """The limit of `scenario`, starting from the force that holds its initial speed (eq. 1's road load)."""
        return cls(scenario.force_rate_max_Nps, dt, cruise_force_N(params, scenario))

    def __call__(self, cmd: Command) -> tuple[Command, bool]:
        limited = False
        if self.step_N is not None and self.previous_N is not None:
            lo, hi = self.previous_N - self.step_N, self.previous_N + self.step_N
            if not lo - 1e-6 <= cmd.force_N <= hi + 1e-6:
                cmd, limited = dataclasses.replace(cmd, force_N=min(max(cmd.force_N, lo), hi)), True
        self.previous_N = cmd.force_N
        return cmd, limited


def cruise_force_N(params: Params, scenario: Scenario) -> float:
    """The wheel force that holds the trip's initial speed on its initial grade (road load, eq. 1), N:
    the force applied before the first command."""
    s = scenario.initial
    return float(resistive_force_N(params.vehicle, s.speed_mps, float(scenario.grade(s.position_m)),
                                   scenario.ambient_K(s.time_s)))


def _step_all(plant: Plant, scenario: Scenario, strategy: Strategy, dt: float,
              progress: Callable[[float], None] | None, stop_when: Callable[[PlantState], str | None] | None = None):
    state = scenario.initial
    rows, events, notes = [], Counter(), []
    reason = "time limit"
    reached = False
    limit_force = ForceRateLimit.for_trip(plant.params, scenario, dt)
    name = getattr(strategy, "name", type(strategy).__name__)
    while True:
        if scenario.destination_m is not None and state.position_m >= scenario.destination_m:
            reached, reason = True, "destination reached"
            break
        if scenario.speed_trace is not None and state.time_s >= scenario.max_time_s - 1e-9:
            reason = "end of the speed trace"
            break
        if state.time_s >= scenario.max_time_s - 1e-9:
            break
        cmd = check_command(name, strategy.command(state), state.time_s)
        cmd, limited = limit_force(cmd)
        try:
            new, rec = plant.step(state, cmd, scenario.grade, scenario.ambient_K, dt)
        except PowerLimitError as exc:
            reason = f"pack power limit: {exc}"
            notes.append(f"run ended at t = {state.time_s:.0f} s: {exc}")
            break
        rows.append(rec.row)
        events.update(rec.events)
        if limited:
            events["force_rate_limited"] += 1
        state = new
        if progress is not None:
            progress(state.time_s)
        why = stop_when(state) if stop_when is not None else None
        if why:
            reason = why
            break
        if "soc_below_min" in rec.events:
            reason = "battery empty"
            notes.append(f"SoC fell below soc_min = {plant.params.battery.soc_min} at t = {state.time_s:.0f} s; "
                         "the vehicle stops there")
            break
    return state, rows, events, notes, reached, reason


def final_row(plant: Plant, state: PlantState, scenario: Scenario, last: dict | None) -> dict:
    """The state at the end of the run: no step follows it, so its powers are zero."""
    row = dict(last) if last else {}
    bat = plant.battery
    row.update(time_s=state.time_s, position_m=state.position_m, speed_mps=state.speed_mps,
               grade=scenario.grade(state.position_m), ambient_K=scenario.ambient_K(state.time_s),
               soc=state.soc, pack_voltage_V=bat.pack_voltage_V(bat.terminal_V(state.soc, state.vc_V, 0.0)),
               pack_current_A=0.0, battery_temp_K=state.battery_temp_K, battery_coldest_temp_K=state.coldest_cell_temp_K,
               cell_near_temp_K=state.cell_near_temp_K, cell_far_temp_K=state.cell_far_temp_K,
               housing_temp_K=state.housing_temp_K, cabin_temp_K=state.cabin_temp_K,
               interior_temp_K=state.interior_temp_K, vc_V=state.vc_V, propulsion_force_N=0.0,
               compressor_rpm=0.0, heater_current_A=0.0)
    for k in ("propulsion_power_W", "hvac_power_W", "heater_power_W", "auxiliary_power_W", "battery_power_W",
              "hvac_heat_W", "ptc_power_W", "cooler_power_W", "joule_heat_W", "brake_power_W", "chemical_power_W",
              "charger_power_W",
              "rc_power_W"):
        row[k] = 0.0
    return row


def final_state(result: SimResult) -> PlantState:
    """The plant's state at the end of a run, from its last row (position, speed, SoC, V_c, the pack's nodes, cabin).

    Parameters
    ----------
    result : SimResult
        A run.

    Returns
    -------
    PlantState
    """
    r = result.timeseries.iloc[-1]
    return PlantState(float(r.time_s), float(r.position_m), float(r.speed_mps), float(r.soc), float(r.vc_V),
                      float(r.cell_near_temp_K), float(r.cabin_temp_K), float(r.interior_temp_K), float(r.cell_far_temp_K),
                      float(r.housing_temp_K))


CHARGE_STEP_S = 2.0  # the charge's slow dynamics (CC over tens of minutes, RC 54 s) at a 2 s step: within 2 s and 0.1 % of 1 s


def charge_after_arrival(params: Params, state: PlantState, scenario: Scenario, dt: float) -> tuple[dict, pd.DataFrame]:
    """The charge at the destination (:func:`aevtool.sim.charge.charge`, at the ambient of the arrival
    time): the summary's ``charge`` section, and the charge's time series (``charge.CHARGE_COLUMNS``; its time from
    the trip's start)."""
    r = charge(params, state, scenario.ambient_K(state.time_s), dt=max(dt, CHARGE_STEP_S))
    keys = ("target_soc", "charger_W", "duration_s", "grid_energy_J", "heating_J", "final_battery_temp_K",
            "start_battery_temp_K", "start_coldest_temp_K", "final_coldest_temp_K", "final_soc", "reached_target",
            "stop_reason", "dc_energy_J", "time_by_limit_s", "energy_balance_residual_J")
    ts = r.timeseries[CHARGE_COLUMNS].reset_index(drop=True)
    ts["time_s"] += state.time_s   # the charge's clock starts at its own 0
    return {k: r.summary[k] for k in keys}, ts


def simulate(params: Params, scenario: Scenario, strategy: Strategy, dt: float = 1.0,
             progress: Callable[[float], None] | None = None, forecast: Scenario | None = None,
             stop_when: Callable[[PlantState], str | None] | None = None) -> SimResult:
    """Run `strategy` on `scenario` in closed loop with the plant, one command every `dt` seconds.

    Parameters
    ----------
    params : Params
        Parameter set (e.g. ``aevtool.load_preset("paper")``).
    scenario : Scenario
        Road, weather, initial state and requirements.
    strategy : Strategy
        The system-level controller (e.g. ``aevtool.MPCStrategy()`` or ``aevtool.make_strategy(name)``).
    dt : float
        Control and plant step in s, in (0, 10]; default 1 s.
    progress : callable, optional
        Called with the simulated time in s after every step.
    forecast : Scenario, optional
        What the strategy is told (e.g. the same trip with a biased ambient forecast); the plant
        always runs on `scenario`. Default: the strategy sees `scenario` itself.
    stop_when : callable, optional
        Called with the state after every step; a non-empty string it returns ends the run there, as the
        summary's ``end_reason`` (e.g. a trip planned again on the way).

    Returns
    -------
    SimResult
        The time series, the summary and the plant's event counts. A run that hits the pack's power
        limit or its SoC floor ends there, with the reason in the summary.
    """
    if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not 0 < dt <= 10:
        raise ValueError(f"simulate(dt = {dt!r}): give a step in s, a number in (0, 10]")
    tau = params.battery.r1_ohm * params.battery.c1_F
    if tau < dt:
        raise ValueError(f"battery.r1_ohm * battery.c1_F = {tau:.3g} s is shorter than dt = {dt} s; "
                         "the ECM's RC branch would not be resolved (use a smaller dt)")
    plant = Plant(params)
    wall0 = time.perf_counter()
    strategy.reset(params, forecast if forecast is not None else scenario, dt)
    state, rows, events, notes, reached, reason = _step_all(plant, scenario, strategy, dt, progress, stop_when)
    ch = charge_df = None
    if scenario.charge_on_arrival and reached and state.soc < params.charging.target_soc:
        ch, charge_df = charge_after_arrival(params, state, scenario, dt)
    wall = time.perf_counter() - wall0  # the drive and the charge
    rows.append(final_row(plant, state, scenario, rows[-1] if rows else None))
    df = pd.DataFrame(rows)
    notes = list(strategy.notes) + notes
    summary = summarise(params, scenario, strategy, df, dt, reached, reason, events, notes, wall)
    summary["charge"] = ch
    summary["trip_and_charge"] = None
    if ch is not None:
        summary["trip_and_charge"] = {"duration_s": summary["arrival_time_s"] + ch["duration_s"],
                                      "pack_energy_J": summary["energy_J"]["total"], "grid_energy_J": ch["grid_energy_J"]}
        if ch["heating_J"] > 0:
            summary["notes"].append(
                f"coldest cell arrived at {state.coldest_cell_temp_K:.2f} K: at the charger the pack heater took "
                f"{ch['heating_J'] / J_PER_KWH:.3f} kWh from the grid"
                + (f", heating the coldest cell to {params.charging.preheat_to_K:.2f} K" if state.coldest_cell_temp_K
                   < params.charging.preheat_to_K else "")
                + f", holding it at {params.charging.preheat_to_K + HOLD_MARGIN_K:.2f} K against the pack's loss to ambient")
    return SimResult(df, summary, events, strategy.predictions() if hasattr(strategy, "predictions") else None,
                     charge_df)


def comfort_violation_Ks(df: pd.DataFrame, band: tuple[float, float] | None, warmup_s: float, dt: float) -> float | None:
    if band is None:
        return None
    steps = df.iloc[:-1]
    after = steps["time_s"] >= warmup_s
    t = steps.loc[after, "cabin_temp_K"].to_numpy()
    outside = np.maximum(band[0] - t, 0.0) + np.maximum(t - band[1], 0.0)
    return float(outside.sum() * dt)


def energies_J(df: pd.DataFrame, dt: float) -> dict[str, float]:
    steps = df.iloc[:-1]
    e = {name: float(steps[f"{name}_power_W"].sum() * dt)
         for name in ("propulsion", "hvac", "heater", "auxiliary", "ptc", "cooler")}
    e["total"] = float(steps["battery_power_W"].sum() * dt)
    # what the cells give (OCV x current): the terminal energy plus their Joule heat and the RC branch's change
    e["chemical"] = float(steps["chemical_power_W"].sum() * dt)
    e["joule"] = float(steps["joule_heat_W"].sum() * dt)
    return e


def summarise(params: Params, scenario: Scenario, strategy: Strategy, df: pd.DataFrame, dt: float,
              reached: bool, reason: str, events: Counter, notes: list[str], wall_s: float) -> dict[str, Any]:
    last = df.iloc[-1]
    arrival = None
    if reached and len(df) >= 2:
        prev = df.iloc[-2]
        dx = last["position_m"] - prev["position_m"]
        frac = (scenario.destination_m - prev["position_m"]) / dx if dx > 0 else 1.0
        arrival = float(prev["time_s"] + frac * dt)
    window = scenario.battery_window_K
    ready = None
    if window is not None:  # every cell in the window: the coldest at or above its floor, the hottest at or below its top
        hottest = max(last["cell_near_temp_K"], last["cell_far_temp_K"])
        ready = bool(reached and window[0] <= last["battery_coldest_temp_K"] and hottest <= window[1])
    energy = energies_J(df, dt)
    distance = float(last["position_m"] - df.iloc[0]["position_m"])
    solver = strategy.solver_stats()
    if (reached and scenario.deadline_s is not None and arrival is not None
            and arrival > scenario.deadline_s + DEADLINE_TOLERANCE_S):
        notes.append(f"arrived {arrival - scenario.deadline_s:.1f} s after the deadline")
    if not reached and scenario.destination_m is not None:
        notes.append(f"destination not reached: {reason}")
    for name, count in sorted(events.items()):
        notes.append(f"{name}: {count} of {len(df) - 1} steps")
    return {
        "schema": 1,
        "command": scenario.command,
        "strategy": strategy.name,
        "strategy_description": strategy.description,
        "preset": params.preset,
        "dt_s": dt,
        "duration_s": float(last["time_s"] - df.iloc[0]["time_s"]),
        "distance_m": distance,
        "destination_m": scenario.destination_m,
        "reached": reached if scenario.destination_m is not None else None,
        "end_reason": reason,
        "arrival_time_s": arrival,
        "deadline_s": scenario.deadline_s,
        "final_soc": float(last["soc"]),
        "final_battery_temp_K": float(last["battery_temp_K"]),
        "final_coldest_cell_temp_K": float(last["battery_coldest_temp_K"]),
        "final_housing_temp_K": float(last["housing_temp_K"]),
        "final_cabin_temp_K": float(last["cabin_temp_K"]),
        "battery_window_K": list(window) if window else None,
        "battery_ready": ready,
        "cabin_comfort_K": list(scenario.cabin_comfort_K) if scenario.cabin_comfort_K else None,
        "cabin_comfort_violation_Ks": comfort_violation_Ks(df, scenario.cabin_comfort_K, scenario.warmup_s, dt),
        "energy_J": energy,
        "energy_Wh_per_km": energy["total"] / 3.6 / distance if distance > 0 else None,
        "solver": solver,
        "wall_time_s": wall_s,
        "scenario": {"name": scenario.name, "grade": scenario.grade.describe(),
                     "ambient_K": scenario.ambient_K.describe(), "warmup_s": scenario.warmup_s,
                     # a speed trace sets the speed (its bounds are only a guard): no bounds to read then
                     "speed_bounds_mps": None if scenario.speed_trace is not None else
                     [scenario.speed_min_mps, scenario.speed_max_mps],
                     "initial": {k: getattr(scenario.initial, k) for k in
                                 ("speed_mps", "soc", "battery_temp_K", "cabin_temp_K")},
                     **scenario.info},
        "parameters": params.as_dict(),
        "notes": notes,
    }

