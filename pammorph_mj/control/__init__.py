"""Displacement feedback (thesis §2.4-2.5): PID and sensor, loop timing, tuning, references and
frequency response.

The public names of the submodules, re-exported one by one.
"""

from pammorph_mj.control.timing import (  # noqa: F401
    control_substeps,
    loop_timing,
)
from pammorph_mj.control.pid import (  # noqa: F401
    INCH_M,
    valve_defaults,
    ANTIWINDUP_CHOICES,
    derivative_tau_from_n,
    PIDParams,
    PIDState,
    pid_initial_state,
    pid_step,
    quantise,
    butterworth_sos,
    sos_initial_state,
    sos_step,
    SensorParams,
    DisplacementController,
    experimental_variant,
    Gains,
)
from pammorph_mj.control.tuning import (  # noqa: F401
    Oscillation,
    measure_oscillation,
    UltimateGain,
    ultimate_gain,
    ZN_RULES,
    ziegler_nichols,
    RelayParams,
    relay_step,
    relay_estimate,
)
from pammorph_mj.control.signals import (  # noqa: F401
    sine_reference,
    ROTOR_HARMONICS,
    rotor_reference,
    bode_point,
    f_phase45_hz,
    f_gain3db_hz,
)
