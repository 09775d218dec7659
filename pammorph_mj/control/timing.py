"""Loop timing: the control period as a whole number of physics steps."""

from __future__ import annotations
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.core.validation import check_range


# ---------------------------------------------------------------------------------------------
# Timing


def control_substeps(physics_dt_s: float, control_dt_s: float) -> int:
    """Number of physics steps in one control period.

    Args:
      physics_dt_s: the MuJoCo / pneumatics time step, s.
      control_dt_s: the controller's sample period, s.
    Returns:
      The integer ``control_dt_s / physics_dt_s`` (>= 1).
    Raises:
      ParameterError: unless the ratio is a whole number within 1e-9 relative.
    """
    check_range("physics_dt_s", physics_dt_s, 0.0, lo_open=True)
    check_range("control_dt_s", control_dt_s, 0.0, lo_open=True)
    ratio = control_dt_s / physics_dt_s
    n = round(ratio)
    if n < 1 or abs(ratio - n) > 1e-9 * ratio:
        raise ParameterError(
            f"control_dt_s={control_dt_s!r} must be a whole multiple (>= 1) of "
            f"physics_dt_s={physics_dt_s!r}; the ratio is {ratio!r}")
    return int(n)


def loop_timing(physics_dt_s: float, control_dt_s, default_control_dt_s: float, controller=None,
                record_every: int = 1) -> tuple[float, int]:
    """Checks the timing arguments of a coupled run and returns (control_dt_s, substeps).

    The one place where every simulation (SPTA, batch, cell) resolves its control period:
    ``control_dt_s`` defaults to the controller's ``pid.dt_s``, else ``default_control_dt_s``; it
    must equal the controller's period and be a whole number of physics steps; ``record_every``
    must be a positive integer.
    """
    if control_dt_s is None:
        control_dt_s = controller.pid.dt_s if controller is not None else default_control_dt_s
    if controller is not None and abs(controller.pid.dt_s - control_dt_s) > 1e-12 * control_dt_s:
        raise ParameterError(f"control_dt_s={control_dt_s!r} differs from the controller's "
                             f"dt_s={controller.pid.dt_s!r}")
    sub = control_substeps(physics_dt_s, control_dt_s)
    if isinstance(record_every, bool) or int(record_every) != record_every or record_every < 1:
        raise ParameterError(f"record_every={record_every!r} must be a positive integer")
    return float(control_dt_s), sub
