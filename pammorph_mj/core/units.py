"""Unit conversions, used only at the edges (data files, experiment definitions, reports).

Inside the package everything is SI with absolute pressures.
"""

P_ATM_PA = 101325.0
PSI_PA = 6894.757293168361
INCH_M = 0.0254
IN3_M3 = INCH_M**3
BAR_PA = 1.0e5
LBF_N = 4.4482216152605
PSF_PA = 47.88025898033584


def psig_to_pa(psig):
    """Gauge psi -> absolute Pa."""
    return psig * PSI_PA + P_ATM_PA


def pa_to_psig(p_pa):
    """Absolute Pa -> gauge psi."""
    return (p_pa - P_ATM_PA) / PSI_PA


def kpa_gauge_to_pa(p_gauge_kpa):
    return p_gauge_kpa * 1e3 + P_ATM_PA


def pa_to_kpa_gauge(p_pa):
    return (p_pa - P_ATM_PA) / 1e3


def in_to_m(length_in):
    return length_in * INCH_M


def m_to_in(length_m):
    return length_m / INCH_M


def in3_to_m3(volume_in3):
    return volume_in3 * IN3_M3
