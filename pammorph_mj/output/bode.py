"""What a Bode plot of a sweep marks: the +-3 dB band, the -3 dB and 45 deg points, the thesis's
corner frequencies, and a phase that reads as a lag growing with frequency.

Pure numpy; experiments add the returned tables and lines to their sweep figures.
"""

from __future__ import annotations

import math

import numpy as np

from pammorph_mj.output.results import Line, Table


def unwrap_lag(phase_deg) -> np.ndarray:
    """The sweep's phase (deg) unwrapped as a lag: each point is taken within (-270, +90] deg of
    the previous one, so a causal lag that grows by more than 180 deg between two sweep points
    (-90 at 20 Hz, then +86 at 40 Hz read as -274) stays continuous; small rises are kept."""
    ph = np.asarray(phase_deg, dtype=float).copy()
    for i in range(1, len(ph)):
        if not (math.isfinite(ph[i]) and math.isfinite(ph[i - 1])):
            continue
        while ph[i] > ph[i - 1] + 90.0:
            ph[i] -= 360.0
        while ph[i] <= ph[i - 1] - 270.0:
            ph[i] += 360.0
    return ph


def marks(name: str, freqs_hz, gain_db, phase_deg, f_gain3db_hz: float, f_phase45_hz: float,
          thesis_hz: dict[str, float] | None = None, band: bool = True,
          who: str = "") -> tuple[list[Table], list[Line], list[Line]]:
    """Tables and lines marking a Bode plot: (tables, lines of the gain panel, lines of the phase panel).

    Gain: the +-3 dB band (dashed) and the point where the gain leaves it (when it does); phase:
    the -45 deg line and the point where the lag reaches it; both: a vertical line at each
    ``thesis_hz`` frequency (label -> Hz). ``band=False`` leaves the band lines out (a second
    controller on the same panels); ``who`` prefixes the point labels."""
    f = np.asarray(freqs_hz, dtype=float)
    g = np.asarray(gain_db, dtype=float)
    ph = np.asarray(phase_deg, dtype=float)
    span = np.array([np.nanmin(f), np.nanmax(f)])
    tables, gain_lines, phase_lines = [], [], []
    if band:
        tables.append(Table(f"{name}_band", {"freq_hz": span, "minus3_db": np.full(2, -3.0),
                                             "plus3_db": np.full(2, 3.0), "minus45_deg": np.full(2, -45.0)}))
        gain_lines += [Line(f"{name}_band", "freq_hz", "minus3_db", "-3 dB", "k--"),
                       Line(f"{name}_band", "freq_hz", "plus3_db", "+3 dB", "k:")]
        phase_lines.append(Line(f"{name}_band", "freq_hz", "minus45_deg", "45 deg lag", "k--"))
    who = f"{who} " if who else ""
    if math.isfinite(f_gain3db_hz):
        g3 = float(np.interp(f_gain3db_hz, f, g))
        tables.append(Table(f"{name}_f3db", {"freq_hz": np.array([f_gain3db_hz]),
                                             "gain_db": np.array([3.0 if g3 > 0 else -3.0])}))
        gain_lines.append(Line(f"{name}_f3db", "freq_hz", "gain_db", f"{who}leaves +-3 dB: {f_gain3db_hz:.3g} Hz", "D"))
    if math.isfinite(f_phase45_hz):
        tables.append(Table(f"{name}_f45", {"freq_hz": np.array([f_phase45_hz]), "phase_deg": np.array([-45.0])}))
        phase_lines.append(Line(f"{name}_f45", "freq_hz", "phase_deg", f"{who}45 deg lag: {f_phase45_hz:.3g} Hz", "D"))
    for k, (label, hz) in enumerate((thesis_hz or {}).items()):
        t = f"{name}_thesis_{k}"
        tables.append(Table(t, {"freq_hz": np.full(2, float(hz)),
                                "gain_db": np.array([np.nanmin(g), np.nanmax(g)]),
                                "phase_deg": np.array([np.nanmin(ph), np.nanmax(ph)])}))
        gain_lines.append(Line(t, "freq_hz", "gain_db", f"thesis: {label} {hz:g} Hz", ":"))
        phase_lines.append(Line(t, "freq_hz", "phase_deg", f"thesis: {label} {hz:g} Hz", ":"))
    return tables, gain_lines, phase_lines
