"""Refrigerant properties that fix the heat-pump cycle (paper eq. 4-7): the CoolProp backend and the
interface every backend offers (the fitted surrogate in :mod:`aevtool.models.refrigerant_surrogate`
is the other).

States (paper Fig. 3): 1 evaporator outlet, 2 compressor outlet, 3 condenser outlet, 4 valve outlet.
* State 1: evaporating at T_e; saturated vapour, or superheated by `superheat_K`.
* State 3: condensing at T_c, P3 = Psat(T_c) (eq. 6); saturated liquid, or subcooled by `subcooling_K`.
* State 2: h2s = h(P3, s1) (eq. 7).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Protocol



# saturation temperature at 101.325 kPa, K (CoolProp; tests/test_hvac.py checks them): an evaporator
# colder than this draws its suction below atmospheric pressure, where air leaks in. CO2's lies below its
# triple point: its suction never is.
NORMAL_BOILING_K = {"R134a": 247.08, "R1234yf": 243.69, "R290": 231.04, "R744": 0.0, "R1234ze(E)": 254.18,
                    "R32": 221.5}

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
