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
from .compressor import efficiencies
from .refrigerant import NORMAL_BOILING_K, ThermoBackend, coolprop_backend

AIR_IN_MAX_ABOVE_ENTRY_K = 90.0
RPM_SEARCH_FACTOR = 2.0  # rpm_for_heat searches up to this multiple of max_rpm (callers clamp at max_rpm)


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

    def __init__(self, p: HVACParams, backend: ThermoBackend | None = None, exp=math.exp):
        self.p = p
        self._exp = exp
        self._psat = None
        if p.compressor_map != "constant":
            from .refrigerant_surrogate import saturation_pressure_fit

            self._psat = saturation_pressure_fit(p.refrigerant)
        if backend is None:
            if p.model == "coolprop":
                backend = coolprop_backend(p.refrigerant, p.superheat_K, p.subcooling_K)
            else:
                from .refrigerant_surrogate import surrogate_backend

                backend = surrogate_backend(p.refrigerant, p.superheat_K, p.subcooling_K)
        self.backend = backend

    def pressure_ratio(self, ambient_K, air_in_K):
        """Condensing over evaporating saturation pressure at an ambient and air-in temperature in K (-)."""
        from .refrigerant_surrogate import ln_saturation_pressure, saturation_pressure_fit

        fit = self._psat or saturation_pressure_fit(self.p.refrigerant)
        p = self.p
        return self._exp(ln_saturation_pressure(air_in_K + p.condenser_approach_K, fit)
                         - ln_saturation_pressure(ambient_K - p.evaporator_approach_K, fit))

    def per_rpm(self, ambient_K: float, air_in_K: float, rpm: float | None = None) -> tuple[float, float]:
        """(heat to air, battery electrical power) per compressor rpm, in W/rpm, at a speed in rpm (which
        matters only with a compressor map; ``hvac.compressor_map``)."""
        p = self.p
        evap = ambient_K - p.evaporator_approach_K
        t = self.backend.thermo(evap, air_in_K + p.condenser_approach_K)
        if self._psat is None:
            eta_is, eta_vol = p.isentropic_efficiency, p.volumetric_efficiency
        else:
            if rpm is None:
                raise ValueError("per_rpm needs the compressor speed with hvac.compressor_map = "
                                 f"{p.compressor_map!r}")
            pr = self.pressure_ratio(ambient_K, air_in_K)
            eta_is, eta_vol = efficiencies(p, pr, rpm, evap + p.superheat_K)
        m = p.displacement_m3 / 60.0 * eta_vol * t.suction_density_kgpm3
        work = t.dh_isentropic_Jpkg / eta_is
        heat = m * (t.h1_Jpkg + work - t.h3_Jpkg)
        electric = m * work / p.motor_efficiency
        return heat, electric

    def suction_below_atmospheric(self, ambient_K: float) -> bool:
        """Whether the evaporator at this ambient (K) runs below atmospheric pressure (air and moisture
        leak into the circuit; a real system limits or stops the compressor there)."""
        return ambient_K - self.p.evaporator_approach_K < NORMAL_BOILING_K.get(self.p.refrigerant, 0.0)

    def cop(self, ambient_K: float, air_in_K: float, rpm: float | None = None) -> float:
        """Heating COP, heat over battery power, at an ambient and air-in temperature in K (and speed, rpm)."""
        heat, electric = self.per_rpm(ambient_K, air_in_K, rpm)
        return heat / electric

    def operate(self, rpm: float, ambient_K: float, entry_K: float, air_flow_WpK: float) -> HVACOutput:
        """Close the air loop: heat(T_AirIn) = m_air cp (T_AirIn - T_entry), solved by Brent's method
        on a bracket [T_entry, T_entry + 90 K] (or the cycle's limit) where the residual changes sign."""
        if rpm <= 0.0:
            return HVACOutput(0.0, entry_K, 0.0, 0.0, math.nan, False)
        lo = entry_K
        hi = min(lo + AIR_IN_MAX_ABOVE_ENTRY_K, self.backend.max_condensing_K - self.p.condenser_approach_K)

        def residual(air_in_K: float) -> float:
            return rpm * self.per_rpm(ambient_K, air_in_K, rpm)[0] - air_flow_WpK * (air_in_K - entry_K)

        # search the backend's fast range first (a surrogate's fit), the rest of the bracket only if needed
        fast = min(hi, getattr(self.backend, "fit_max_condensing_K", hi + 1e9) - self.p.condenser_approach_K)
        limited = False
        if lo < fast < hi and residual(fast) <= 0.0:
            air_in = brentq(residual, lo, fast, xtol=1e-9, rtol=1e-12)
        else:
            limited = residual(hi) > 0.0
            air_in = hi if limited else brentq(residual, fast if lo < fast < hi else lo, hi, xtol=1e-9, rtol=1e-12)
        if limited:
            # the condensing temperature is at the cycle's limit: the compressor cannot run faster than
            # the speed whose condenser heat the air stream takes at that temperature
            rpm = self._rpm_delivering(air_flow_WpK * (air_in - entry_K), ambient_K, air_in, rpm)
        heat, electric = self.per_rpm(ambient_K, air_in, rpm)
        return HVACOutput(rpm, air_in, rpm * heat, rpm * electric, heat / electric, limited)

    def _rpm_delivering(self, heat_W: float, ambient_K: float, air_in_K: float, upper_rpm: float) -> float:
        """The speed whose condenser heat at this air-in temperature is `heat_W` (linear in rpm without a
        compressor map, a root find with one); `upper_rpm` where even that speed falls short."""
        if self._psat is None:
            return heat_W / self.per_rpm(ambient_K, air_in_K)[0]

        def f(r: float) -> float:
            return r * self.per_rpm(ambient_K, air_in_K, r)[0] - heat_W

        if f(upper_rpm) <= 0.0:
            return upper_rpm
        return brentq(f, 0.0, upper_rpm, xtol=1e-9, rtol=1e-12)

    def rpm_for_heat(self, heat_W: float, ambient_K: float, entry_K: float,
                     air_flow_WpK: float) -> float:
        """Compressor speed that delivers `heat_W` to the air stream (inverse of :meth:`operate`)."""
        if heat_W <= 0.0:
            return 0.0
        air_in = entry_K + heat_W / air_flow_WpK
        return self._rpm_delivering(heat_W, ambient_K, air_in, RPM_SEARCH_FACTOR * self.p.max_rpm)
