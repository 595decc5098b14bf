"""Vapour-compression heat pump in heating mode (paper eq. 4-7).

States (paper Fig. 3): 1 evaporator outlet, 2 compressor outlet, 3 condenser outlet, 4 valve outlet.
* State 1: evaporating at T_e = T_amb - approach; saturated vapour, or superheated by `superheat_K`.
* State 3: condensing at T_c = T_AirIn + approach, P3 = Psat(T_c) (eq. 6); saturated liquid, or
  subcooled by `subcooling_K`.
* State 2: h2s = h(P3, s1) (eq. 7); h2 = h1 + (h2s - h1) / eta_isentropic.
* Mass flow (paper-notes item 3): m = displacement * rpm / 60 * eta_volumetric * rho1.
* W_compressor = m (h2 - h1) (eq. 4); battery power W / eta_motor (eq. 5); heat to the air
  m (h2 - h3); COP = heat / battery power.

Heat and work are proportional to rpm, so the thermodynamics reduce to four functions of the two
saturation temperatures (:class:`CycleThermo`), supplied either by CoolProp or by the fitted
surrogate (:mod:`aevtool.models.refrigerant`, :mod:`aevtool.models.refrigerant_surrogate`). The air-side temperature and the condenser state depend
on each other; :meth:`HeatPump.operate` solves that loop with a bracketed root find (Brent).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from scipy.optimize import brentq

from ..params import HVACParams
from .refrigerant import NORMAL_BOILING_K, ThermoBackend, coolprop_backend

AIR_IN_MAX_ABOVE_ENTRY_K = 90.0


@dataclass(frozen=True)
class HVACOutput:
    """One operating point of the heat pump with its air loop closed."""

    rpm: float
    air_in_K: float
    heat_W: float        # to the cabin air stream
    electric_W: float    # at the pack
    cop: float           # heat / electric (nan when off)
    limited: bool        # air-in temperature hit the cycle's upper limit


class HeatPump:
    """The heat pump of eq. (4)-(7) with a chosen thermodynamic backend."""

    def __init__(self, p: HVACParams, backend: ThermoBackend | None = None):
        self.p = p
        if backend is None:
            if p.model == "coolprop":
                backend = coolprop_backend(p.refrigerant, p.superheat_K, p.subcooling_K)
            else:
                from .refrigerant_surrogate import surrogate_backend

                backend = surrogate_backend(p.refrigerant, p.superheat_K, p.subcooling_K)
        self.backend = backend
        self._swept_m3ps_per_rpm = p.displacement_m3 / 60.0 * p.volumetric_efficiency

    def per_rpm(self, ambient_K: float, air_in_K: float) -> tuple[float, float]:
        """(heat to air, battery electrical power) per compressor rpm, in W/rpm."""
        p = self.p
        t = self.backend.thermo(ambient_K - p.evaporator_approach_K, air_in_K + p.condenser_approach_K)
        m = self._swept_m3ps_per_rpm * t.suction_density_kgpm3
        work = t.dh_isentropic_Jpkg / p.isentropic_efficiency
        heat = m * (t.h1_Jpkg + work - t.h3_Jpkg)
        electric = m * work / p.motor_efficiency
        return heat, electric

    def suction_below_atmospheric(self, ambient_K: float) -> bool:
        """Whether the evaporator at this ambient (K) runs below atmospheric pressure (air and moisture
        leak into the circuit; a real system limits or stops the compressor there)."""
        return ambient_K - self.p.evaporator_approach_K < NORMAL_BOILING_K.get(self.p.refrigerant, 0.0)

    def cop(self, ambient_K: float, air_in_K: float) -> float:
        heat, electric = self.per_rpm(ambient_K, air_in_K)
        return heat / electric

    def operate(self, rpm: float, ambient_K: float, entry_K: float, air_flow_WpK: float) -> HVACOutput:
        """Close the air loop: heat(T_AirIn) = m_air cp (T_AirIn - T_entry), solved by Brent's method
        on a bracket [T_entry, T_entry + 90 K] (or the cycle's limit) where the residual changes sign."""
        if rpm <= 0.0:
            return HVACOutput(0.0, entry_K, 0.0, 0.0, math.nan, False)
        lo = entry_K
        hi = min(lo + AIR_IN_MAX_ABOVE_ENTRY_K, self.backend.max_condensing_K - self.p.condenser_approach_K)

        def residual(air_in_K: float) -> float:
            return rpm * self.per_rpm(ambient_K, air_in_K)[0] - air_flow_WpK * (air_in_K - entry_K)

        # search the backend's fast range first (a surrogate's fit), the rest of the bracket only if needed
        fast = min(hi, getattr(self.backend, "fit_max_condensing_K", hi + 1e9) - self.p.condenser_approach_K)
        limited = False
        if lo < fast < hi and residual(fast) <= 0.0:
            air_in = brentq(residual, lo, fast, xtol=1e-9, rtol=1e-12)
        else:
            limited = residual(hi) > 0.0
            air_in = hi if limited else brentq(residual, fast if lo < fast < hi else lo, hi, xtol=1e-9, rtol=1e-12)
        heat, electric = self.per_rpm(ambient_K, air_in)
        if limited:
            # the condensing temperature is at the cycle's limit: the compressor cannot run faster than
            # the speed whose condenser heat the air stream takes at that temperature
            rpm = air_flow_WpK * (air_in - entry_K) / heat
        return HVACOutput(rpm, air_in, rpm * heat, rpm * electric, heat / electric, limited)

    def rpm_for_heat(self, heat_W: float, ambient_K: float, entry_K: float,
                     air_flow_WpK: float) -> float:
        """Compressor speed that delivers `heat_W` to the air stream (inverse of :meth:`operate`)."""
        if heat_W <= 0.0:
            return 0.0
        air_in = entry_K + heat_W / air_flow_WpK
        return heat_W / self.per_rpm(ambient_K, air_in)[0]
