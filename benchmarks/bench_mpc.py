"""MPC speed on case study 1: time per control step (median, p95, max) for the compiled OSQP path
and for CVXPY's own solve of the same QPs, against OSQP's own solve time, and the case study's wall
time.

    python benchmarks/bench_mpc.py
"""
from __future__ import annotations

import time

import numpy as np

from aevtool.control.mpc import MPCStrategy
from aevtool.params import load_preset
from aevtool.sim.simulate import simulate
from aevtool.studies.case_studies import case_study_1
from aevtool.units import J_PER_KWH


def run(fast: bool):
    p = load_preset()
    m = MPCStrategy(fast=fast)
    t = time.perf_counter()
    r = simulate(p, case_study_1(), m)
    wall = time.perf_counter() - t
    step = np.array(m.solve_ms)
    osqp = np.array(m.osqp_ms)
    return wall, step, osqp, r.summary


def main() -> None:
    import cvxpy  # noqa: F401  (import time kept out of the measurements)

    rows = []
    for label, fast in (("compiled OSQP (default)", True), ("CVXPY solve (reference)", False)):
        wall, step, osqp, s = run(fast)
        rows.append((label, wall, step, osqp, s))
    base = rows[0][1]
    print(f"{'path':26} {'wall s':>7} {'ratio':>6} {'step med':>9} {'p95':>7} {'max':>7} {'OSQP med':>9} {'p95':>7} "
          f"{'fails':>5} {'total kWh':>9}")
    for label, wall, step, osqp, s in rows:
        print(f"{label:26} {wall:7.2f} {wall / base:6.2f} {np.median(step):8.2f}ms {np.percentile(step, 95):6.2f} "
              f"{step.max():7.1f} {np.median(osqp):8.2f}ms {np.percentile(osqp, 95):6.2f} "
              f"{s['solver']['failures']:5d} {s['energy_J']['total'] / J_PER_KWH:9.3f}")
    from aevtool.control.optimal.ocp import solve_optimal

    t = time.perf_counter()
    sol = solve_optimal(load_preset(), case_study_1())
    st = sol.stats
    print(f"{'optimum (IPOPT, whole trip)':26} {time.perf_counter() - t:7.2f} {(time.perf_counter() - t) / base:6.2f} "
          f"{1e3 * st['solve_s'] / st['iterations']:8.2f}ms per IPOPT iteration, {st['iterations']} iterations, "
          f"{st['steps']} steps; cells {st['chemical_J'] / J_PER_KWH:.3f} kWh, terminal {st['terminal_J'] / J_PER_KWH:.3f} kWh")
    print(f"fallbacks (compiled path): {rows[0][4]['solver']['fallbacks']}")
    print("step = the MPC's whole control step (parameters along the previous plan, QP update, solve, "
          "read-out); OSQP = OSQP's own solve time for the same QP. Wall time includes reset (QP compile).")


if __name__ == "__main__":
    main()
