"""The Festo MPYE-5-1/8HF-010-B proportional 5/3-way spool valve (thesis §2.2, §2.3.5, Fig. 18–20).

Signal 0–10 V, neutral 4.8 V. Below the deadband (4.3 V) port 2 connects to the supply and
port 4 to exhaust; above it (5.3 V) the reverse. Inside the deadband both ports see a small leak
to supply and to exhaust. Each port therefore has two orifices, "in" (supply -> port) and "ex"
(port -> exhaust), whose areas are tables over the signal voltage.

The thesis's measured tables (Fig. 20) are not numeric. :func:`areas_from_nominal_flow` derives
defaults from the datasheet's 700 l/min standard nominal flow; :meth:`ValveAreas.from_csv` loads
measured tables (or those fitted by :mod:`pammorph_mj.physics.pneumatics.characterisation`).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from pammorph_mj.core.errors import ParameterError
from pammorph_mj.physics.pneumatics.air import Air
from pammorph_mj.physics.pneumatics.orifice import OrificeLaw, mass_flow
from pammorph_mj.core.validation import check_range

PATHS = ("in2", "ex2", "in4", "ex4")


@dataclasses.dataclass(frozen=True)
class ValveSpec:
    """Datasheet and model constants of the valve: the values and their sources live only in
    ``data/pneumatics.toml [valve]`` (:func:`pammorph_mj.physics.pneumatics.load_valve_spec`)."""

    nominal_flow_l_per_min: float
    nominal_p_up_bar_gauge: float
    nominal_dp_bar: float
    signal_min_v: float
    signal_max_v: float
    neutral_v: float
    deadband_low_v: float
    deadband_high_v: float
    leak_area_fraction: float
    exhaust_area_ratio: float
    closing_margin_v: float
    spool_time_constant_s: float

    def __post_init__(self):
        V_MIN, V_MAX = self.signal_min_v, self.signal_max_v
        check_range("valve.signal_max_v", V_MAX, V_MIN, 100.0, lo_open=True)
        check_range("valve.nominal_flow_l_per_min", self.nominal_flow_l_per_min, 1.0, 1e5)
        check_range("valve.nominal_p_up_bar_gauge", self.nominal_p_up_bar_gauge, 0.1, 20.0)
        check_range("valve.nominal_dp_bar", self.nominal_dp_bar, 0.01, self.nominal_p_up_bar_gauge)
        check_range("valve.deadband_low_v", self.deadband_low_v, V_MIN, self.neutral_v, lo_open=True)
        check_range("valve.deadband_high_v", self.deadband_high_v, self.neutral_v, V_MAX, hi_open=True)
        check_range("valve.neutral_v", self.neutral_v, V_MIN, V_MAX)
        check_range("valve.leak_area_fraction", self.leak_area_fraction, 0.0, 0.2)
        check_range("valve.exhaust_area_ratio", self.exhaust_area_ratio, 0.1, 10.0)
        check_range("valve.closing_margin_v", self.closing_margin_v, 0.01,
                    min(self.deadband_low_v - V_MIN, V_MAX - self.deadband_high_v))
        check_range("valve.spool_time_constant_s", self.spool_time_constant_s, 0.0, 1.0)

    def check_signal(self, voltage_v, name="valve voltage"):
        """Refuses signals outside the valve's input range (signal_min_v to signal_max_v)."""
        return check_range(name, voltage_v, self.signal_min_v, self.signal_max_v)


@dataclasses.dataclass(frozen=True)
class ValveAreas:
    """Orifice area (m^2) of each path against signal voltage, linearly interpolated.

    Attributes:
      voltage_v: strictly increasing breakpoints covering ``signal_v``.
      in2, ex2, in4, ex4: areas at the breakpoints, >= 0.
      deadband_v: (low, high) edges of the leak region (the valve's deadband_low_v, deadband_high_v).
      signal_v: (min, max) input range the breakpoints must cover; None: not checked.
    """

    voltage_v: np.ndarray
    in2: np.ndarray
    ex2: np.ndarray
    in4: np.ndarray
    ex4: np.ndarray
    deadband_v: tuple[float, float]
    signal_v: tuple[float, float] | None = None

    def __post_init__(self):
        v = np.asarray(self.voltage_v, dtype=float)
        if v.ndim != 1 or v.size < 2 or np.any(np.diff(v) <= 0):
            raise ParameterError("valve areas: voltage_v must be a strictly increasing 1-D list")
        if self.signal_v is not None and (v[0] > self.signal_v[0] or v[-1] < self.signal_v[1]):
            raise ParameterError(f"valve areas: voltage_v must cover [{self.signal_v[0]}, {self.signal_v[1]}] V, "
                                 f"got [{v[0]}, {v[-1]}]")
        for name in PATHS:
            a = np.asarray(getattr(self, name), dtype=float)
            if a.shape != v.shape:
                raise ParameterError(f"valve areas: {name} has {a.size} values for {v.size} voltages")
            check_range(f"valve areas: {name}", a, 0.0, 1e-3)
            object.__setattr__(self, name, a)
        object.__setattr__(self, "voltage_v", v)

    def area(self, path: str, voltage_v):
        """Area of one path (``in2``, ``ex2``, ``in4``, ``ex4``) at the given voltage(s)."""
        return np.interp(voltage_v, self.voltage_v, getattr(self, path))

    def port(self, port: int, voltage_v):
        """(inflow area, exhaust area) of port 2 or 4."""
        return self.area(f"in{port}", voltage_v), self.area(f"ex{port}", voltage_v)

    def in_deadband(self, voltage_v):
        lo, hi = self.deadband_v
        v = np.asarray(voltage_v)
        return (v >= lo) & (v <= hi)

    def to_csv(self, path: Path | str) -> None:
        data = np.column_stack([self.voltage_v] + [getattr(self, p) for p in PATHS])
        np.savetxt(path, data, delimiter=",", header="voltage_v,in2_m2,ex2_m2,in4_m2,ex4_m2",
                   comments="", fmt="%.10g")

    @classmethod
    def from_csv(cls, path: Path | str, deadband_v, signal_v=None) -> "ValveAreas":
        """Loads a table with columns voltage_v,in2_m2,ex2_m2,in4_m2,ex4_m2 (header required)."""
        path = Path(path)
        try:
            with open(path) as fh:
                header = [h.strip() for h in fh.readline().split(",")]
            data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        except (OSError, ValueError) as exc:
            raise ParameterError(f"{path}: cannot read valve area table ({exc})") from None
        expected = ["voltage_v", "in2_m2", "ex2_m2", "in4_m2", "ex4_m2"]
        if header != expected:
            raise ParameterError(f"{path}: header must be {','.join(expected)}, got {','.join(header)}")
        return cls(data[:, 0], data[:, 1], data[:, 2], data[:, 3], data[:, 4], tuple(deadband_v),
                   None if signal_v is None else tuple(signal_v))


def nominal_max_area(spec: ValveSpec, air: Air, law: OrificeLaw) -> float:
    """Full-open area that passes the datasheet's standard nominal flow with the given law.

    The nominal flow q_nN is a volume flow at standard conditions (ISO 8778: rho_0 = 1.185
    kg/m^3), measured from p_1 = 6 bar gauge to p_2 = p_1 - 1 bar.
    """
    p_u = spec.nominal_p_up_bar_gauge * 1e5 + air.p_atm_pa
    p_d = p_u - spec.nominal_dp_bar * 1e5
    m_target = spec.nominal_flow_l_per_min * 1e-3 / 60.0 * law.iso_rho0_kg_m3
    per_area = float(mass_flow(1.0, p_u, p_d, air, law))
    return m_target / per_area


def areas_from_nominal_flow(spec: ValveSpec, air: Air, law: OrificeLaw) -> ValveAreas:
    """Default tables: area linear in the signal's distance beyond the deadband edge.

    Port 2 opens to supply from the deadband's low edge (4.3 V) to fully open at 0 V, and to
    exhaust from the high edge (5.3 V) to fully open at 10 V; port 4 is the mirror image. Inside
    the deadband every path has the leak area; each path closes fully ``closing_margin_v`` past
    the deadband edge on its closed side (the spool overlaps the land there).
    """
    a_max = nominal_max_area(spec, air, law)
    a_leak = spec.leak_area_fraction * a_max
    a_ex = spec.exhaust_area_ratio * a_max
    lo, hi, dm = spec.deadband_low_v, spec.deadband_high_v, spec.closing_margin_v
    V_MIN, V_MAX = spec.signal_min_v, spec.signal_max_v
    v = np.array([V_MIN, lo - dm, lo, hi, hi + dm, V_MAX])
    in2 = np.array([a_max, a_leak + (a_max - a_leak) * dm / (lo - V_MIN), a_leak, a_leak, 0.0, 0.0])
    ex2 = np.array([0.0, 0.0, a_leak, a_leak, a_leak + (a_ex - a_leak) * dm / (V_MAX - hi), a_ex])
    in4 = np.array([0.0, 0.0, a_leak, a_leak, a_leak + (a_max - a_leak) * dm / (V_MAX - hi), a_max])
    ex4 = np.array([a_ex, a_leak + (a_ex - a_leak) * dm / (lo - V_MIN), a_leak, a_leak, 0.0, 0.0])
    return ValveAreas(v, in2, ex2, in4, ex4, (lo, hi), (V_MIN, V_MAX))


def spool_step(u_eff_v, u_cmd_v, dt_s: float, time_constant_s: float):
    """First-order spool response (datasheet: 5 ms), exact for a command held over dt."""
    if time_constant_s <= 0.0:
        return np.broadcast_to(np.asarray(u_cmd_v, dtype=float), np.shape(u_eff_v)).copy()
    k = 1.0 - np.exp(-dt_s / time_constant_s)
    return u_eff_v + (u_cmd_v - u_eff_v) * k


def check_voltage(voltage_v, spec: ValveSpec, name="valve voltage"):
    """Refuses signals outside the valve's input range (``spec.check_signal``)."""
    return spec.check_signal(voltage_v, name)
