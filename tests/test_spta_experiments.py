"""The two SPTA experiments run in quick mode through the CLI and report the promised figures."""

import json

import pytest

from pammorph_mj import cli


@pytest.fixture(scope="module")
def summaries(tmp_path_factory):
    out = {}
    for eid in ("spta-open-loop", "spta-closed-loop"):
        d = tmp_path_factory.mktemp(eid)
        assert cli.main(["run", eid, "--quick", "--out", str(d)]) == 0
        out[eid] = (json.loads((d / "summary.json").read_text()), d)
    return out


def test_open_loop_summary(summaries):
    s, d = summaries["spta-open-loop"]
    assert s["cases"]
    for c in s["cases"]:
        assert c["displacement_pp_in"] > 0.0
        assert c["p_max_gauge_kpa"] > c["p_min_gauge_kpa"]
    # the dynamic run settles where the statics say (3 % at 90 psig, SPEC §1, without friction):
    # inside the band where the braid friction holds the plate (Eq. 3 with +-F_c)
    lo, hi = s["steady_90psig"]["static_band"]
    assert lo < s["steady_strain_90psig_static"] < hi
    assert lo - 1e-4 <= s["steady_strain_90psig"] <= hi + 1e-4
    assert (d / "recording.rrd").exists() and list(d.glob("*.png"))


def test_closed_loop_summary(summaries):
    s, d = summaries["spta-closed-loop"]
    # the steady 90 psig strain of the closed-loop run's plant: inside the braid friction's band
    # around the statics' ~3 %
    lo, hi = s["steady_90psig"]["static_band"]
    assert lo - 1e-4 <= s["steady_strain_90psig"] <= hi + 1e-4
    assert 0.025 < s["steady_strain_90psig"] < 0.035
    for k in ("ku", "tu_s", "kp", "ki", "kd"):
        assert s["zn"][k] > 0.0
    # ZN PID rules applied to the measured ku, tu
    assert s["zn"]["kp"] == pytest.approx(0.6 * s["zn"]["ku"])
    assert s["zn"]["kd"] == pytest.approx(0.6 * s["zn"]["ku"] * s["zn"]["tu_s"] / 8)
    freqs = {b["freq_hz"] for b in s["bode"]}
    assert len(freqs) >= 3
    for b in s["bode"]:
        assert set(b) == {"controller", "freq_hz", "gain_db", "phase_deg"}
        assert b["controller"] in ("PI", "PID")
    for kind in ("PI", "PID"):
        assert set(s[kind]) >= {"f_phase45_hz", "f_gain3db_hz"}
    assert 0.0 < s["rotor_tracking_rms_in"] < 0.1
    # the lowest sweep point tracks: gain within 1 dB for both controllers
    low = min(freqs)
    assert all(abs(b["gain_db"]) < 1.0 for b in s["bode"] if b["freq_hz"] == low)
    assert (d / "recording.rrd").exists()
