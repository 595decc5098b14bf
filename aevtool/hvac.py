"""Vapour-compression heat pump in heating mode (paper eq. 4-7), on CoolProp.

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
surrogate in :mod:`aevtool.hvac_surrogate`. The air-side temperature and the condenser state depend
on each other; :meth:`HeatPump.operate` solves that loop with a bracketed root find (Brent).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Protocol

from scipy.optimize import brentq

from .params import HVACParams

AIR_IN_MAX_ABOVE_ENTRY_K = 90.0


@dataclass(frozen=True)
class CycleThermo:
    """Refrigerant properties that fix the cycle at given evaporating/condensing temperatures."""

    suction_density_kgpm3: float   # rho1
    h1_Jpkg: float                 # evaporator outlet
    dh_isentropic_Jpkg: float      # h2s - h1
    h3_Jpkg: float                 # condenser outlet


class ThermoBackend(Protocol):
    max_condensing_K: float

    def thermo(self, evap_K: float, cond_K: float) -> CycleThermo: ...


class CoolPropBackend:
    """Exact cycle properties from CoolProp's reference equation of state."""

    def __init__(self, refrigerant: str, superheat_K: float, subcooling_K: float):
        import CoolProp.CoolProp as CP

        self._CP = CP
        self.refrigerant = refrigerant
        self.superheat_K = superheat_K
        self.subcooling_K = subcooling_K
        self.critical_K = CP.PropsSI("Tcrit", refrigerant)
        self.triple_K = CP.PropsSI("Ttriple", refrigerant)
        self.max_condensing_K = self.critical_K - 2.0
        self._state = CP.AbstractState("HEOS", refrigerant)

    def suction(self, evap_K: float) -> tuple[float, float, float]:
        """(rho1, h1, s1) at the evaporator outlet (State 1)."""
        st, CP = self._state, self._CP
        if self.superheat_K > 0:
            st.update(CP.QT_INPUTS, 1.0, evap_K)
            st.update(CP.PT_INPUTS, st.p(), evap_K + self.superheat_K)
        else:
            st.update(CP.QT_INPUTS, 1.0, evap_K)
        return st.rhomass(), st.hmass(), st.smass()

    def thermo(self, evap_K: float, cond_K: float) -> CycleThermo:
        if not (self.triple_K < evap_K < cond_K <= self.max_condensing_K):
            raise ValueError(
                f"heat-pump cycle needs {self.triple_K:.1f} K < T_evap ({evap_K:.2f} K) < "
                f"T_cond ({cond_K:.2f} K) <= {self.max_condensing_K:.1f} K for {self.refrigerant}"
            )
        rho1, h1, s1 = self.suction(evap_K)
        p3, h3 = self.condenser_outlet(cond_K)
        self._state.update(self._CP.PSmass_INPUTS, p3, s1)
        return CycleThermo(rho1, h1, self._state.hmass() - h1, h3)

    def condenser_outlet(self, cond_K: float) -> tuple[float, float]:
        """(P3 = Psat(T_cond) (eq. 6), h3) at the condenser outlet."""
        st, CP = self._state, self._CP
        st.update(CP.QT_INPUTS, 0.0, cond_K)
        p3, h3 = st.p(), st.hmass()
        if self.subcooling_K > 0:
            st.update(CP.PT_INPUTS, p3, cond_K - self.subcooling_K)
            h3 = st.hmass()
        return p3, h3

    def saturation_pressure_Pa(self, temp_K: float) -> float:
        return self._CP.PropsSI("P", "T", temp_K, "Q", 0, self.refrigerant)


@lru_cache(maxsize=8)
def coolprop_backend(refrigerant: str, superheat_K: float, subcooling_K: float) -> CoolPropBackend:
    return CoolPropBackend(refrigerant, superheat_K, subcooling_K)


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
                from .hvac_surrogate import surrogate_backend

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

        limited = residual(hi) > 0.0
        air_in = hi if limited else brentq(residual, lo, hi, xtol=1e-6, rtol=1e-10)
        heat, electric = self.per_rpm(ambient_K, air_in)
        return HVACOutput(rpm, air_in, air_flow_WpK * (air_in - entry_K), rpm * electric,
                          heat / electric, limited)

    def rpm_for_heat(self, heat_W: float, ambient_K: float, entry_K: float,
                     air_flow_WpK: float) -> float:
        """Compressor speed that delivers `heat_W` to the air stream (inverse of :meth:`operate`)."""
        if heat_W <= 0.0:
            return 0.0
        air_in = entry_K + heat_W / air_flow_WpK
        return heat_W / self.per_rpm(ambient_K, air_in)[0]
