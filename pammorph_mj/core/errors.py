"""Exceptions that the CLI turns into one-line messages.

Every exception here survives pickling (a process pool or a Dask worker sends it back to the
main process), attributes included.
"""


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
        self.reason = message
        self.time_s = time_s
        self.state = state
        self.partial = partial

    def __reduce__(self):
        return (type(self), (self.reason, self.time_s, self.state, self.partial))


class RunInterrupted(KeyboardInterrupt):
    """SIGINT (or SIGTERM, see :class:`Terminated`) arrived inside a run loop.

    A KeyboardInterrupt, so nothing that catches ``Exception`` swallows it; carries what the
    loop had recorded, like :class:`SimulationDiverged`.

    Attributes:
      time_s, state, partial: as for SimulationDiverged.
      signal_name: "SIGINT" or "SIGTERM".
    """

    def __init__(self, time_s, state, partial=None, signal_name="SIGINT"):
        super().__init__(f"interrupted ({signal_name}) at t = {time_s:.6g} s")
        self.time_s = time_s
        self.state = state
        self.partial = partial
        self.signal_name = signal_name

    def __reduce__(self):
        return (type(self), (self.time_s, self.state, self.partial, self.signal_name))


class Terminated(KeyboardInterrupt):
    """Raised by the CLI's SIGTERM handler, so a terminated run unwinds like an interrupted one."""


def interrupted(exc: KeyboardInterrupt, time_s, state, partial) -> RunInterrupted:
    """The :class:`RunInterrupted` a run loop raises for ``exc`` caught at ``time_s``."""
    name = "SIGTERM" if isinstance(exc, Terminated) else "SIGINT"
    return RunInterrupted(float(time_s), state, partial, name)
