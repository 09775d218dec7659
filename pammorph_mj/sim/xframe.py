"""Quasi-static procedures on the x-frame model: hold a displacement, sweep the stroke."""

from __future__ import annotations
import dataclasses
import mujoco
import numpy as np
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.core.validation import check_range
from pammorph_mj.models.xframe import XFrame, virtual_work_force_ratio
from pammorph_mj.sim import loop


# --------------------------------------------------------------------------------------------
# Quasi-static solution on a position-held cap
# --------------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class HoldPoint:
    """One quasi-static equilibrium (SI).

    Attributes:
      leg_angle_rad: mean of the two leg angles.
      active_length_m: L_y.
      pam_length_m: mean L_a of the two PAMs.
      pam_tension_n: summed PAM tension F_x.
      output_force_n: F_y on the cap.
      vw_force_ratio: F_y / F_x by virtual work at this configuration.
      max_pin_gap_m: largest connect violation.
      symmetry_error_m: :meth:`XFrame.symmetry_error_m`.
      residual_speed: largest |qvel| when settled.
    """

    leg_angle_rad: float
    active_length_m: float
    pam_length_m: float
    pam_tension_n: float
    output_force_n: float
    vw_force_ratio: float
    max_pin_gap_m: float
    symmetry_error_m: float
    residual_speed: float


class _HoldPlant:
    """The x-frame on its test machine as a plant of the one loop: the run's input signal is the
    crosshead target (m), held; the PAM motors keep the tension set before the run."""

    view_fields = ("qpos",)

    def __init__(self, xf: XFrame):
        self.xf = xf
        self.model = xf.model
        self.valve_actuators = (xf._head,)
        self.default_control_dt_s = 10 * float(xf.model.opt.timestep)   # the speed check's period
        cap = xf.cap_qpos
        self.channels = {"displacement_m": lambda v: v.qpos[..., cap]}

    def measurement(self, view):
        return view.qpos[..., self.xf.cap_qpos]

    def check(self, view):
        return None   # the loop's own policy (MuJoCo's bad-state resets) covers the linkage

    def failure_state(self, view) -> dict:
        return {"cap_m": float(view.qpos[self.xf.cap_qpos])}


def hold(xf: XFrame, displacement_m: float, pam_tension_n: float, *, settle_s: float = 0.05,
         passes: int = 3, speed_tol: float = 1e-7) -> HoldPoint:
    """Holds the cap near ``displacement_m`` with the crosshead servo under a constant PAM pull.

    Each pass runs the one loop (:func:`pammorph_mj.sim.loop.run`) for ``settle_s`` or until
    every |qvel| < ``speed_tol`` (checked every 10 steps), then moves the servo target by the
    remaining position error, so the cap ends at the asked displacement up to the last pass's
    correction. The equilibrium does not depend on servo gain, damping or mass.
    """
    check_range("pam_tension_n", pam_tension_n, 0.0, xf.params.pam.max_tension_n)
    xf.set_pam_tension(0.5 * pam_tension_n)  # F_x is the sum over the two PAMs
    target = displacement_m
    plant = _HoldPlant(xf)
    dt = float(xf.model.opt.timestep)
    n_steps = (max(1, int(round(settle_s / dt))) // 10) * 10
    for _ in range(passes):
        xf.set_crosshead(target)
        if n_steps:
            loop.run(plant, xf.data, n_steps * dt, lambda t, x=target: x, record_every=n_steps,
                     stop_when=lambda d: float(np.max(np.abs(d.qvel))) < speed_tol)
        target += displacement_m - xf.displacement_m()
    mujoco.mj_forward(xf.model, xf.data)
    return HoldPoint(
        leg_angle_rad=float(np.mean(xf.leg_angles_rad())),
        active_length_m=xf.active_length_m(),
        pam_length_m=float(np.mean(xf.pam_lengths_m())),
        pam_tension_n=float(np.sum(xf.pam_tension_n())),
        output_force_n=xf.output_force_n(),
        vw_force_ratio=virtual_work_force_ratio(xf),
        max_pin_gap_m=float(np.max(xf.pin_gaps_m())),
        symmetry_error_m=xf.symmetry_error_m(),
        residual_speed=float(np.max(np.abs(xf.data.qvel))),
    )


def quasi_static_sweep(xf: XFrame, n_points: int, pam_tension_n: float, **hold_kw) -> dict[str, np.ndarray]:
    """Holds the cap at ``n_points`` displacements evenly over the start-to-100 % travel.

    Returns:
      column name -> array (n_points,): the :class:`HoldPoint` fields plus ``displacement_m``.
    """
    if n_points < 2:
        raise ParameterError(f"n_points={n_points!r} must be at least 2")
    xf.reset()
    targets = np.linspace(0.0, xf.params.geometry.travel_m, n_points)
    points = [hold(xf, float(x), pam_tension_n, **hold_kw) for x in targets]
    out = {f.name: np.array([getattr(p, f.name) for p in points]) for f in dataclasses.fields(HoldPoint)}
    out["displacement_m"] = out["active_length_m"] - xf.params.geometry.active_length_start_m
    return out
