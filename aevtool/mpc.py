"""System-level MPC (paper section IV) as a convex QP in CVXPY, solved by OSQP with warm start.

The formulation is in docs/mpc.md. In short: the horizon is a grid in *distance* from the vehicle
to the charger (it always reaches the destination and shrinks as the trip goes on); its first
`fine_steps` intervals are one control step long, the rest share the remaining distance. With
kinetic energy as the speed state the vehicle dynamics and the propulsion energy (F dx at the
wheels, F/eta or F eta_regen at the pack) are exact and linear. Time enters through dt = dx / v,
linearised around the previous plan, as do the thermal steps' durations, the Joule heat and the
pack voltage in the SoC update (successive linearisation; one QP per control step). The decisions
are motor and friction force, heater power and heat-pump heat; the paper's set-points follow from
them through the inverse lower-level laws. The heat pump's battery power is a convex function of
its heat at each ambient temperature; the QP holds it by six tangent planes fitted at reset.
Comfort, battery window on arrival, deadline and SoC floor are soft with reported slack.
"""
from __future__ import annotations

import math
import time
import warnings
from collections import Counter

import numpy as np

from . import controllers
from .battery import load_ocv
from .cabin import air_entry_temp_K, cabin_heat_capacity_JpK
from .hvac import HeatPump
from .params import Params
from .plant import Command, PlantState
from .scenario import Scenario

N_TANGENTS = 6
AMBIENT_GRID_POINTS = 9
KJ = 1e-3  # the QP works in kJ, kN, kW, m, s, K
KINETIC_SCALE_KJ = 100.0
TEMP_NOMINAL_K = 300.0
SOC_SCALE = 1e-3                      # the SoC variable is in per mille
SOC_SLACK_WEIGHT_PER_PERMILLE = 3e3   # kJ; one per mille of SoC is ~300 kJ at the pack
SPEED_SLACK_WEIGHT_PER_KJ = 50.0      # a speed bound is held unless it cannot be (e.g. at the start)
PROXIMAL_WEIGHTS = (1e-2, 1e-3, 1e-3)  # kJ/kN^2, kJ/kW^2, kJ/kW^2


class HVACMap:
    """Battery power of the heat pump as a convex piecewise-linear function of its heat output,
    tabulated over ambient temperature: W(Q; T_amb) >= slope_j Q + intercept_j (fresh-air entry)."""

    def __init__(self, heat_pump: HeatPump, air_flow_WpK: float, max_rpm: float, ambient_lo: float,
                 ambient_hi: float):
        self.ambient = np.linspace(ambient_lo, ambient_hi, AMBIENT_GRID_POINTS)
        self.q_max_W = np.empty(len(self.ambient))
        self.slope = np.empty((len(self.ambient), N_TANGENTS))
        self.intercept_W = np.empty((len(self.ambient), N_TANGENTS))
        fractions = np.linspace(0.08, 0.92, N_TANGENTS)
        for i, amb in enumerate(self.ambient):
            q_max = heat_pump.operate(max_rpm, amb, amb, air_flow_WpK).heat_W
            self.q_max_W[i] = q_max

            def power(q: float) -> float:
                rpm = heat_pump.rpm_for_heat(q, amb, amb, air_flow_WpK)
                return rpm * heat_pump.per_rpm(amb, amb + q / air_flow_WpK)[1]

            for j, f in enumerate(fractions):
                q, h = f * q_max, 0.02 * q_max
                s = (power(q + h) - power(q - h)) / (2 * h)
                self.slope[i, j] = s
                self.intercept_W[i, j] = power(q) - s * q

    def at(self, ambient_K: np.ndarray):
        """(q_max_W, slopes, intercepts_W) interpolated to each ambient temperature."""
        a = np.clip(ambient_K, self.ambient[0], self.ambient[-1])
        q = np.interp(a, self.ambient, self.q_max_W)
        slope = np.stack([np.interp(a, self.ambient, self.slope[:, j]) for j in range(N_TANGENTS)], axis=1)
        icpt = np.stack([np.interp(a, self.ambient, self.intercept_W[:, j]) for j in range(N_TANGENTS)], axis=1)
        return q, slope, icpt


class MPCProblem:
    """The parametrised QP (built once; DPP, so each solve only updates parameter values)."""

    def __init__(self, n: int, kinetic_nominal_kJ: float, soc_nominal: float):
        import cvxpy as cp

        self.n = n
        P = lambda shape=(), **kw: cp.Parameter(shape, **kw)  # noqa: E731
        self.E0, self.Tb0, self.Tc0, self.soc0 = P(), P(), P(), P()
        self.e_keep, self.e_gain_dx = P(n), P(n)          # kinetic energy step (drag, implicit-midpoint)
        self.e_const = P(n)                              # minus the grade + rolling work, kJ
        self.fm_lo, self.fm_hi = P(n), P(n)              # motor force bounds, kN
        self.dx_over_eta, self.dx_eta_regen = P(n, nonneg=True), P(n, nonneg=True)
        self.dt = P(n, nonneg=True)                      # interval durations along the previous plan
        self.tb_keep, self.tb_gain, self.tb_const = P(n), P(n), P(n)
        self.tc_keep, self.tc_gain, self.tc_const = P(n), P(n), P(n)
        self.q_max = P(n, nonneg=True)                   # heat-pump heat, kW
        self.hv_slope_dt = P((n, N_TANGENTS))
        self.hv_icpt_dt = P((n, N_TANGENTS))
        self.kappa = P(n, nonneg=True)                   # SoC per kJ at the pack
        self.kappa_dt = P(n, nonneg=True)                # SoC per kW of heater over the interval
        self.soc_const = P(n)                            # SoC for auxiliary + Joule along the plan
        self.time_coef = P(n, nonneg=True)
        self.time_budget = P()                           # deadline - now - linearisation constant
        self.comfort_lo = P(n + 1)
        self.comfort_hi = P(n + 1)
        self.comfort_weight = P(n + 1, nonneg=True)
        self.window_lo, self.window_hi = P(), P()
        self.e_min, self.e_max = P(), P()
        self.ph_max = P(n, nonneg=True)                  # heater power bound, kW (with reserve)
        self.tb_max, self.soc_min = P(), P()
        self.w = P(2, nonneg=True)                       # w1 (HVAC), w2 (propulsion)
        self.heater_cost = P(n, nonneg=True)             # w3 * dt: heater energy weight per kW
        self.slack_w = P(5, nonneg=True)                 # window, deadline, soc, force-rate, speed
        self.fm_bar, self.ph_bar, self.q_bar = P(n), P(n), P(n)
        V = lambda shape=(), **kw: cp.Variable(shape, **kw)  # noqa: E731
        # States are offset and scaled to O(1)-O(10) for OSQP's sake; E, Tb, Tc, soc are expressions
        # in kJ, K, K and per unit.
        self._e, self._tb, self._tc, self._soc = V(n + 1), V(n + 1), V(n + 1), V(n + 1)
        self.E = kinetic_nominal_kJ + KINETIC_SCALE_KJ * self._e
        self.Tb = TEMP_NOMINAL_K + self._tb
        self.Tc = TEMP_NOMINAL_K + self._tc
        self.soc = soc_nominal + SOC_SCALE * self._soc
        self.Fm, self.Fb = V(n), V(n, nonpos=True)
        self.Ph, self.Q = V(n, nonneg=True), V(n, nonneg=True)
        self.ep, self.ehv = V(n), V(n, nonneg=True)
        self.s_c, self.s_soc = V(n + 1, nonneg=True), V(n + 1, nonneg=True)
        self.s_w, self.s_t = V(nonneg=True), V(nonneg=True)
        self.s_v = V(n, nonneg=True)                     # speed-bound slack, kJ of kinetic energy

        E, Tb, Tc, soc = self.E, self.Tb, self.Tc, self.soc
        mul = cp.multiply
        cons = [
            E[0] == self.E0, Tb[0] == self.Tb0, Tc[0] == self.Tc0, soc[0] == self.soc0,
            E[1:] == mul(self.e_keep, E[:-1]) + mul(self.e_gain_dx, self.Fm + self.Fb) + self.e_const,
            E[1:] + self.s_v >= self.e_min, E[1:] - self.s_v <= self.e_max,
            self.Fm >= self.fm_lo, self.Fm <= self.fm_hi,
            self.ep >= mul(self.dx_over_eta, self.Fm), self.ep >= mul(self.dx_eta_regen, self.Fm),
            Tb[1:] == mul(self.tb_keep, Tb[:-1]) + mul(self.tb_gain, self.Ph) + self.tb_const,
            Tc[1:] == mul(self.tc_keep, Tc[:-1]) + mul(self.tc_gain, self.Q) + self.tc_const,
            self.Ph <= self.ph_max, self.Q <= self.q_max, Tb <= self.tb_max,
            soc[1:] == soc[:-1] - mul(self.kappa, self.ep + self.ehv) - mul(self.kappa_dt, self.Ph) - self.soc_const,
            self._soc + self.s_soc >= (self.soc_min - soc_nominal) / SOC_SCALE,
            cp.sum(mul(self.time_coef, E[:-1] + E[1:])) >= -self.time_budget - self.s_t,
            Tc + self.s_c >= self.comfort_lo, Tc - self.s_c <= self.comfort_hi,
            Tb[n] + self.s_w >= self.window_lo, Tb[n] - self.s_w <= self.window_hi,
        ]
        for j in range(N_TANGENTS):
            cons.append(self.ehv >= mul(self.hv_slope_dt[:, j], self.Q) + self.hv_icpt_dt[:, j])
        objective = (self.w[0] * cp.sum(self.ehv) + self.w[1] * cp.sum(self.ep) + self.heater_cost @ self.Ph
                     + self.slack_w[0] * self.s_w + self.slack_w[1] * self.s_t
                     + self.slack_w[2] * cp.sum(self.s_soc) + self.comfort_weight @ self.s_c
                     + self.slack_w[4] * cp.sum(self.s_v)
                     + self.slack_w[3] * cp.sum_squares(self.Fm[1:] - self.Fm[:-1])
                     + PROXIMAL_WEIGHTS[0] * cp.sum_squares(self.Fm - self.fm_bar)
                     + PROXIMAL_WEIGHTS[1] * cp.sum_squares(self.Ph - self.ph_bar)
                     + PROXIMAL_WEIGHTS[2] * cp.sum_squares(self.Q - self.q_bar))
        self.problem = cp.Problem(cp.Minimize(objective), cons)

    def is_dpp(self) -> bool:
        return self.problem.is_dpp()


class MPCStrategy:
    """Receding-horizon system-level controller; :meth:`command` returns the paper's three outputs."""

    name = "mpc"
    description = "system-level MPC (CVXPY + OSQP), distance-domain horizon to the charger"

    def __init__(self, iterations_at_start: int = 4, solver_options: dict | None = None):
        self.iterations_at_start = iterations_at_start
        self.solver_options = {"eps_abs": 1e-3, "eps_rel": 1e-3, "max_iter": 4000, "polish": False,
                               "adaptive_rho_interval": 25,
                               **(solver_options or {})}
        self.notes: list[str] = []

    # ---- set-up -----------------------------------------------------------------------------
    def reset(self, params: Params, scenario: Scenario, dt: float) -> None:
        if scenario.destination_m is None or scenario.deadline_s is None:
            raise ValueError("the MPC needs a scenario with a destination and a deadline")
        self.params, self.scenario, self.dt = params, scenario, dt
        m = params.mpc
        self.n = int(m.nodes)
        self.fine = int(m.fine_steps)
        self.heat_pump = HeatPump(params.hvac)
        self.ocv = load_ocv(params.battery.ocv_table)
        c = params.cabin
        self.air_flow_WpK = c.air_flow_kgps * c.air_cp_JpkgK
        amb = scenario.ambient_K.array(np.linspace(0, scenario.max_time_s, 200))
        self.hvac_map = HVACMap(self.heat_pump, self.air_flow_WpK, params.hvac.max_rpm,
                                float(amb.min()) - 2.0, float(amb.max()) + 2.0)
        self.notes = []
        self.solve_ms: list[float] = []
        self.osqp_ms: list[float] = []
        self.failures = self.fallbacks = 0
        self.statuses: Counter = Counter()
        self._warned_unreachable = False
        self.plan = None
        s0 = scenario.initial
        mean_speed = (scenario.destination_m - s0.position_m) / scenario.deadline_s
        self.qp = MPCProblem(self.n, 0.5 * params.vehicle.mass_kg * mean_speed**2 * KJ, s0.soc)
        self.plan = self._initial_plan(s0, mean_speed)
        for _ in range(self.iterations_at_start):
            self._solve(s0, record=False)

    def _initial_plan(self, s: PlantState, speed_mps: float) -> dict:
        x = np.array([s.position_m, self.scenario.destination_m])
        v = min(max(speed_mps, self.scenario.speed_min_mps), self.scenario.speed_max_mps)
        return {"x": x, "t": s.time_s + (x - x[0]) / v, "v": np.full(2, v), "q_W": np.zeros(2),
                "ph_W": np.zeros(2), "tc_K": np.full(2, s.cabin_temp_K), "fm_N": np.zeros(2),
                "fb_N": np.zeros(2), "i_cell_A": np.zeros(2)}

    def _grid(self, s: PlantState) -> np.ndarray:
        remaining = self.scenario.destination_m - s.position_m
        step = max(s.speed_mps, 1.0) * self.dt
        fine = self.fine
        if fine * step >= 0.5 * remaining:
            return s.position_m + np.linspace(0.0, remaining, self.n + 1)
        head = s.position_m + step * np.arange(fine + 1)
        tail = np.linspace(head[-1], self.scenario.destination_m, self.n - fine + 1)[1:]
        return np.concatenate([head, tail])

    # ---- one QP ---------------------------------------------------------------------------------
    def _set_parameters(self, s: PlantState, x: np.ndarray) -> dict:
        p, sc, qp, n = self.params, self.scenario, self.qp, self.n
        veh, bat, cab = p.vehicle, p.battery, p.cabin
        plan = self.plan
        dx = np.diff(x)
        v_bar = np.maximum(np.interp(x, plan["x"], plan["v"]), 1.0)
        v_bar[0] = max(s.speed_mps, 1.0)
        e_bar = 0.5 * veh.mass_kg * v_bar**2
        e_mid = 0.5 * (e_bar[:-1] + e_bar[1:])
        v_mid = np.sqrt(2 * e_mid / veh.mass_kg)
        dt = dx / v_mid
        t_nodes = s.time_s + np.concatenate([[0.0], np.cumsum(dt)])
        t_mid = 0.5 * (t_nodes[:-1] + t_nodes[1:])
        amb = sc.ambient_K.array(t_mid)
        # vehicle: implicit-midpoint drag, exact grade work over each interval
        gamma = veh.air_density_kgpm3 * veh.frontal_area_m2 * veh.drag_coeff / veh.mass_kg
        g = sc.grade.mean_over(x[:-1], x[1:])
        cos_t, sin_t = 1 / np.sqrt(1 + g**2), g / np.sqrt(1 + g**2)
        f_grade_kN = (veh.rolling_coeff * cos_t + sin_t) * veh.mass_kg * veh.gravity_mps2 * KJ
        denom = 1 + 0.5 * gamma * dx
        qp.e_keep.value = (1 - 0.5 * gamma * dx) / denom
        qp.e_gain_dx.value = dx / denom
        qp.e_const.value = -dx * f_grade_kN / denom
        vlim = np.maximum(v_mid, 1.0)
        qp.fm_hi.value = np.minimum(veh.max_force_N, veh.max_power_W * veh.drivetrain_efficiency / vlim) * KJ
        qp.fm_lo.value = -np.minimum(veh.max_force_N, veh.max_regen_power_W / (max(veh.regen_efficiency, 1e-9) * vlim)) * KJ
        qp.dx_over_eta.value = dx / veh.drivetrain_efficiency
        qp.dx_eta_regen.value = dx * veh.regen_efficiency
        qp.dt.value = dt
        # battery thermal (pack level), exact first-order step with the input held
        C_b, UA_b = bat.heat_capacity_pack_JpK, bat.ua_pack_WpK
        i_cell = np.interp(x[:-1], plan["x"], plan["i_cell_A"])
        joule_pack_W = bat.n_cells * (bat.r0_ohm + bat.r1_ohm) * i_cell**2
        a = np.exp(-dt * UA_b / C_b)
        qp.tb_keep.value = a
        qp.tb_gain.value = (1 - a) / UA_b / KJ
        qp.tb_const.value = (1 - a) * (amb + joule_pack_W / UA_b)
        # cabin air: C dT = Q - (UA + (1 - r) m cp)(T - T_amb)
        C_c = cabin_heat_capacity_JpK(cab)
        UA_c = cab.ua_WpK + (1 - cab.recirculation) * self.air_flow_WpK
        a = np.exp(-dt * UA_c / C_c)
        qp.tc_keep.value = a
        qp.tc_gain.value = (1 - a) / UA_c / KJ
        qp.tc_const.value = (1 - a) * amb
        reserve = np.full(n, 1.0 - p.mpc.actuator_reserve)
        reserve[0] = 1.0
        q_max, slope, icpt = self.hvac_map.at(amb)
        qp.q_max.value = q_max * KJ * reserve
        qp.hv_slope_dt.value = slope * dt[:, None]
        qp.hv_icpt_dt.value = icpt * KJ * dt[:, None]
        # SoC: charge = energy / pack OCV along the plan
        soc_bar = np.interp(x[:-1], plan["x"], plan["soc"]) if "soc" in plan else np.full(n, s.soc)
        ocv_pack = np.interp(soc_bar, self.ocv.soc, self.ocv.ocv_V) * bat.n_series
        q_pack = bat.capacity_As * bat.n_parallel
        qp.kappa.value = 1 / (q_pack * ocv_pack * KJ)
        qp.kappa_dt.value = qp.kappa.value * dt
        qp.soc_const.value = (p.auxiliary.power_W + joule_pack_W) * dt / (q_pack * ocv_pack)
        # deadline: sum dt_k (1.5 - 0.5 E_mid/E_mid_bar) <= budget
        qp.time_coef.value = 0.25 * dt / (e_mid * KJ)
        margin = p.mpc.deadline_margin_s
        qp.time_budget.value = (sc.deadline_s - margin - s.time_s) - 1.5 * dt.sum()
        # comfort after warm-up, bounds
        # a node is held to the comfort band if it, or the interval that follows it, is after warm-up
        after = t_nodes >= sc.warmup_s
        after[:-1] |= t_nodes[1:] > sc.warmup_s
        lo, hi = sc.cabin_comfort_K if sc.cabin_comfort_K else (0.0, 1000.0)
        qp.comfort_lo.value = np.where(after, lo + p.mpc.comfort_margin_K, 0.0)
        qp.comfort_hi.value = np.full(n + 1, hi - p.mpc.comfort_margin_K)
        w_c = p.mpc.comfort_slack_weight_perKs * KJ
        qp.comfort_weight.value = w_c * np.concatenate([[0.0], dt])
        wlo, whi = sc.battery_window_K
        qp.window_lo.value = wlo + p.mpc.window_margin_K
        qp.window_hi.value = whi - p.mpc.window_margin_K
        qp.e_min.value = 0.5 * veh.mass_kg * sc.speed_min_mps**2 * KJ
        qp.e_max.value = 0.5 * veh.mass_kg * sc.speed_max_mps**2 * KJ
        qp.ph_max.value = bat.heater_max_power_W * KJ * reserve
        qp.tb_max.value = bat.temp_max_K
        qp.soc_min.value = bat.soc_min
        qp.w.value = np.array([p.mpc.w_hvac, p.mpc.w_propulsion])
        qp.heater_cost.value = p.mpc.w_heater * dt
        qp.slack_w.value = np.array([p.mpc.window_slack_weight_perK * KJ, p.mpc.deadline_slack_weight_pers * KJ,
                                     SOC_SLACK_WEIGHT_PER_PERMILLE, p.mpc.force_rate_weight,
                                     SPEED_SLACK_WEIGHT_PER_KJ])
        qp.fm_bar.value = np.interp(x[:-1], plan["x"], plan["fm_N"]) * KJ
        qp.ph_bar.value = np.interp(x[:-1], plan["x"], plan["ph_W"]) * KJ
        qp.q_bar.value = np.interp(x[:-1], plan["x"], plan["q_W"]) * KJ
        qp.E0.value = 0.5 * veh.mass_kg * s.speed_mps**2 * KJ
        qp.Tb0.value = s.battery_temp_K
        qp.Tc0.value = s.cabin_temp_K
        qp.soc0.value = s.soc
        return {"x": x, "t": t_nodes, "dt": dt, "amb": amb, "q_pack": q_pack, "ocv_pack": ocv_pack}

    def _solve(self, s: PlantState, record: bool = True) -> bool:
        import cvxpy as cp

        x = self._grid(s)
        ctx = self._set_parameters(s, x)
        qp = self.qp
        t0 = time.perf_counter()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # "inaccurate" is counted below instead
                qp.problem.solve(solver=cp.OSQP, warm_start=True, **self.solver_options)
            status = qp.problem.status
            ok = status in ("optimal", "optimal_inaccurate") and qp.E.value is not None
        except cp.error.SolverError:
            status, ok = "solver_error", False
        if record:
            self.statuses[status] += 1
        elapsed = (time.perf_counter() - t0) * 1e3
        if record:
            self.solve_ms.append(elapsed)
            stats = qp.problem.solver_stats
            if stats is not None and stats.solve_time is not None:
                self.osqp_ms.append(stats.solve_time * 1e3)
        if not ok:
            if record:
                self.failures += 1
            return False
        veh = self.params.vehicle
        E = np.maximum(qp.E.value / KJ, 1.0)
        v = np.sqrt(2 * E / veh.mass_kg)
        bat = self.params.battery
        p_batt_W = (qp.ep.value + qp.ehv.value) / KJ / ctx["dt"] + qp.Ph.value / KJ + self.params.auxiliary.power_W
        i_cell = p_batt_W / (ctx["ocv_pack"] / bat.n_series) / bat.n_cells
        pad = lambda a: np.concatenate([a, a[-1:]])  # noqa: E731
        self.plan = {"x": x, "t": ctx["t"], "v": v, "q_W": pad(qp.Q.value / KJ), "ph_W": pad(qp.Ph.value / KJ),
                     "tc_K": qp.Tc.value, "tb_K": qp.Tb.value, "soc": qp.soc.value,
                     "fm_N": pad(qp.Fm.value / KJ), "fb_N": pad(qp.Fb.value / KJ), "i_cell_A": pad(i_cell),
                     "slack": {"window_K": float(qp.s_w.value), "deadline_s": float(qp.s_t.value),
                               "soc": float(qp.s_soc.value.max()) * SOC_SCALE, "comfort_K": float(qp.s_c.value[1:].max())}}
        if record and float(qp.s_soc.value.max()) > 0.1 and not self._warned_unreachable:
            self._warned_unreachable = True
            self.notes.append(f"t = {s.time_s:.0f} s: the MPC's plan needs the SoC below soc_min = "
                              f"{bat.soc_min}: the destination cannot be reached with the energy left")
        return True

    # ---- the control law ------------------------------------------------------------------------
    def command(self, s: PlantState) -> Command:
        ok = self._solve(s)
        if ok:
            force = self.plan["fm_N"][0] + self.plan["fb_N"][0]
            # OSQP meets bounds to its tolerance; the actuators' own ranges are exact
            heater_W = min(self.plan["ph_W"][0], self.params.battery.heater_max_power_W)
            heat_W = min(self.plan["q_W"][0], self.qp.q_max.value[0] / KJ)
        else:
            self.fallbacks += 1
            plan = self.plan
            force = float(np.interp(s.position_m, plan["x"], plan["fm_N"] + plan["fb_N"]))
            heater_W = float(np.interp(s.position_m, plan["x"], plan["ph_W"]))
            heat_W = float(np.interp(s.position_m, plan["x"], plan["q_W"]))
        return self.to_command(s, force, heater_W, heat_W)

    def to_command(self, s: PlantState, force_N: float, heater_W: float, heat_W: float) -> Command:
        """Map the plan's first decisions onto the paper's outputs through the inverse P laws."""
        p = self.params
        current = math.sqrt(max(heater_W, 0.0) / p.battery.heater_resistance_ohm)
        amb = self.scenario.ambient_K(s.time_s)
        entry = air_entry_temp_K(p.cabin, s.cabin_temp_K, amb)
        rpm = self.heat_pump.rpm_for_heat(max(heat_W, 0.0), amb, entry, self.air_flow_WpK) if heat_W > 1.0 else 0.0
        return Command(force_N,
                       controllers.battery_setpoint_for_current_K(p.controllers, s.battery_temp_K, current),
                       controllers.cabin_setpoint_for_rpm_K(p.controllers, s.cabin_temp_K, rpm))

    def solver_stats(self) -> dict:
        ms = np.array(self.solve_ms) if self.solve_ms else np.array([math.nan])
        osqp = np.array(self.osqp_ms) if self.osqp_ms else np.array([math.nan])
        return {"steps": len(self.solve_ms), "median_ms": float(np.median(ms)), "p95_ms": float(np.percentile(ms, 95)),
                "max_ms": float(ms.max()), "osqp_median_ms": float(np.median(osqp)),
                "failures": self.failures, "fallbacks": self.fallbacks, "statuses": dict(self.statuses)}
