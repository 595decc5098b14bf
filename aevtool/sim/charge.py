"""The charge after arrival: CC-CV under the BMS's limits (the plating map at the coldest cell, the car's peak
current, the cells' voltage limit, the charger's power), the pack heater fed by the charger while the coldest cell
is cold, stepped by the same plant as the drive (so Joule heat warms the pack while it charges and the energy books
close the same way)."""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import pandas as pd

from ..models.charging import HOLD_MARGIN_K, LIMITS, cell_power_for_current_W, charge_current_A
from ..models.profiles import constant
from ..params import Params
from .lower_level import battery_setpoint_for_current_K, heater_current_A
from .plant import Command, Plant, PlantState

MAX_CHARGE_S = 6 * 3600.0
COOLING_BAND_K = 2.0  # the chiller runs from nothing at cool_above_K - 2 K to full power at cool_above_K
CHARGE_COLUMNS = ["time_s", "soc", "current_A", "voltage_V", "charger_power_W", "grid_power_W", "heater_power_W",
                  "cooler_power_W", "battery_temp_K", "battery_coldest_temp_K", "housing_temp_K", "cabin_temp_K", "limit"]


CHARGE_SCHEMA = 1   # summary.json of a charge (docs/output-contract.md)


@dataclass
class ChargeResult:
    """One charge.

    Attributes
    ----------
    timeseries : pandas.DataFrame
        A row per step (CHARGE_COLUMNS, SI units; current and power into the pack positive).
    summary : dict
        The summary (docs/output-contract.md: durations in s, energies in J).
    final_state : PlantState or None
        The pack's state when the charge ends (its time the charge's duration after the start's), from which a
        trip drives on; None for a charge read back from its files.
    """

    timeseries: pd.DataFrame
    summary: dict
    final_state: PlantState | None = None

    def write(self, out_dir: str | Path) -> list[Path]:
        """Write ``timeseries.csv``, ``summary.json``, ``report.md`` and ``figures/charge.png`` into `out_dir`;
        returns the files written.

        Parameters
        ----------
        out_dir : str or Path
            The output folder (created if missing).
        """
        from .charge_report import write_charge

        return write_charge(self, Path(out_dir), CHARGE_COLUMNS)

    @classmethod
    def read(cls, folder: str | Path) -> "ChargeResult":
        """A charge written by :meth:`write` (or ``aevtool charge``) loaded back.

        Parameters
        ----------
        folder : str or Path
            The folder written.
        """
        import json

        from ..fileio import require_files

        folder = require_files(folder, ("timeseries.csv", "summary.json"), "a charge written by aevtool")
        summary = json.loads((folder / "summary.json").read_text())
        if summary.get("command") != "charge":
            raise ValueError(f"{folder}: its summary.json is not a charge's (command {summary.get('command')!r})")
        return cls(pd.read_csv(folder / "timeseries.csv"), summary)

    def plot(self):
        """Power with the limit that binds, SoC and the battery's temperature against time: a matplotlib Figure."""
        from ..plotting import Figures
        from .charge_report import charge_figures

        return charge_figures(self)["charge.png"].draw(Figures)

    def __repr__(self) -> str:
        s = self.summary
        return (f"ChargeResult({s['start_soc']:.3g} -> {s['final_soc']:.3g} in {s['duration_s'] / 60:.1f} min on "
                f"{s['charger_W'] / 1e3:.0f} kW, {s['grid_energy_J'] / 3.6e6:.2f} kWh from the grid)")


def charge(params: Params, state: PlantState, ambient_K: float, target_soc: float | None = None,
           charger_W: float | None = None, dt: float = 1.0) -> ChargeResult:
    """Charge a parked pack from `state` to `target_soc`.

    Parameters
    ----------
    params : Params
        Parameter set (``params.charging`` holds the limits and the charger).
    state : PlantState
        The pack's state on arrival (SoC, V_c, the pack's temperatures); speed is set to 0.
    ambient_K : float
        Ambient temperature while charging, K.
    target_soc : float, optional
        Default ``params.charging.target_soc``.
    charger_W : float, optional
        The charger's DC power limit in W; default ``params.charging.charger_power_W``.
    dt : float
        Step, s.

    Returns
    -------
    ChargeResult
    """
    c, b = params.charging, params.battery
    target = c.target_soc if target_soc is None else float(target_soc)
    charger = c.charger_power_W if charger_W is None else float(charger_W)
    if not 0.0 < target <= b.soc_max:
        raise ValueError(f"target SoC {target:g} is outside (0, {b.soc_max:g}] (battery.soc_max)")
    if target <= state.soc:
        raise ValueError(f"target SoC {target:g} is not above the start SoC {state.soc:.4g}: nothing to charge")
    if not 0.0 < charger <= 1e6:
        raise ValueError(f"charger power {charger:g} W is outside (0, 1e6] W")
    plant = Plant(params)
    bat, n = plant.battery, plant.battery.n_cells
    lumped = plant.network.lumped
    amb = constant(ambient_K)
    flat = constant(0.0)
    s = replace(state, speed_mps=0.0)
    rows, stop = [], "time limit"
    while s.time_s - state.time_s < MAX_CHARGE_S:
        if s.soc >= target:
            stop = "target reached"
            break
        emf = bat.ocv_V(s.soc) - s.vc_V
        v_bus = bat.pack_voltage_V(emf)  # the bus before the charge current's drop (the heater's voltage, nearly)
        # the BTMS law holds the coldest cell just above preheat_to_K, its set-point raised by the current that holds
        # the pack there against its loss (so the P law leaves no offset below it)
        hold_K = c.preheat_to_K + HOLD_MARGIN_K
        feed_A = bat.heater_current_for_power_A(b.ua_pack_WpK * (hold_K - ambient_K), v_bus)
        setpoint = battery_setpoint_for_current_K(params.controllers, hold_K, feed_A)
        heater_A, _ = heater_current_A(params.controllers, b, setpoint, s.coldest_cell_temp_K)
        heater_A = min(heater_A, float(bat.heater_current_limit_A(v_bus)))
        heater_W = min(bat.heater_power_W(heater_A, v_bus), max(charger - params.auxiliary.power_W, 0.0))
        # the chiller takes the charge's Joule heat above cool_above_K (a proportional band below it)
        cooling_W = b.cooler_max_heat_W * min(max((s.hottest_cell_temp_K - c.cool_above_K) / COOLING_BAND_K + 1.0, 0.0), 1.0)
        other = heater_W + params.auxiliary.power_W + cooling_W / b.cooler_cop
        temps = s.cell_temps_K(lumped)
        r0 = bat.r0_ohm(temps, s.soc)
        i, limit = charge_current_A(b, c, n, temps, emf, charger, other, s.soc, r0_ohm=r0)
        if limit == "voltage" and i < c.cutoff_current_A:
            stop = "constant-voltage phase ended (cut-off current)"
            break
        dc_W = n * cell_power_for_current_W(b, emf, i, r0_ohm=r0) + other
        cmd = Command(0.0, battery_setpoint_for_current_K(params.controllers, s.coldest_cell_temp_K,
                                                          bat.heater_current_for_power_A(heater_W, v_bus)),
                      s.cabin_temp_K, dc_W, battery_cooling_W=cooling_W)
        new, rec = plant.step(s, cmd, flat, amb, dt)
        r = rec.row
        rows.append({"time_s": s.time_s - state.time_s, "soc": s.soc, "current_A": -r["pack_current_A"],
                     "voltage_V": r["pack_voltage_V"], "charger_power_W": dc_W,
                     "grid_power_W": dc_W / c.charger_efficiency, "heater_power_W": r["heater_power_W"],
                     "cooler_power_W": r["cooler_power_W"],
                     "battery_temp_K": s.battery_temp_K, "battery_coldest_temp_K": s.coldest_cell_temp_K,
                     "housing_temp_K": s.housing_temp_K, "cabin_temp_K": s.cabin_temp_K, "limit": limit,
                     "chemical_power_W": -r["chemical_power_W"], "joule_heat_W": r["joule_heat_W"],
                     "auxiliary_power_W": r["auxiliary_power_W"], "rc_power_W": r["rc_power_W"]})
        s = new
    books = ["chemical_power_W", "joule_heat_W", "auxiliary_power_W", "rc_power_W"]
    df = pd.DataFrame(rows, columns=CHARGE_COLUMNS + books)
    e = {k: float(df[k].sum() * dt) for k in ("charger_power_W", "grid_power_W", "heater_power_W", "cooler_power_W", *books)}
    summary = {
        "schema": CHARGE_SCHEMA, "command": "charge", "preset": params.preset,
        "target_soc": target, "charger_W": charger, "start_soc": state.soc, "final_soc": s.soc,
        "start_battery_temp_K": state.battery_temp_K, "final_battery_temp_K": s.battery_temp_K,
        "start_coldest_temp_K": state.coldest_cell_temp_K, "final_coldest_temp_K": s.coldest_cell_temp_K,
        "ambient_K": ambient_K, "duration_s": float(s.time_s - state.time_s), "stop_reason": stop,
        "reached_target": s.soc >= target - 1e-9,
        "grid_energy_J": e["grid_power_W"], "dc_energy_J": e["charger_power_W"], "heating_J": e["heater_power_W"],
        "stored_chemical_J": e["chemical_power_W"], "joule_J": e["joule_heat_W"], "auxiliary_J": e["auxiliary_power_W"],
        "cooling_J": e["cooler_power_W"],
        "charger_losses_J": e["grid_power_W"] - e["charger_power_W"],
        "energy_balance_residual_J": e["charger_power_W"] - e["chemical_power_W"] - e["joule_heat_W"]
        - e["heater_power_W"] - e["auxiliary_power_W"] - e["rc_power_W"] - e["cooler_power_W"],
        "time_by_limit_s": {k: float((df["limit"] == k).sum() * dt) for k in LIMITS if k != "done"},
        "parameters": {"charging": params.as_dict()["charging"]},
    }
    return ChargeResult(df, summary, s)
