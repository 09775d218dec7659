"""Exceptions that the CLI turns into one-line messages."""


class PammorphError(Exception):
    """Base class of every error the project raises on purpose."""


class ParameterError(PammorphError, ValueError):
    """A parameter is missing, misspelt or outside its allowed range.

    The message always names the field and, where it applies, the allowed range.
    """


class SimulationDiverged(PammorphError, RuntimeError):
    """A simulation left its valid state space.

    Attributes:
      time_s: simulated time at which the divergence was detected.
      state: a dict of named state values at that time.
      partial: whatever result the experiment had recorded so far (or None).
    """

    def __init__(self, message, time_s, state, partial=None):
        super().__init__(f"{message} at t = {time_s:.6g} s; state: "
                         + ", ".join(f"{k}={v}" for k, v in state.items()))
        self.time_s = time_s
        self.state = state
        self.partial = partial
