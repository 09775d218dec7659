"""runs/index.md: every experiment of the catalogue appears, run ones with figures, plots, notes, links."""

from __future__ import annotations

import json
import re

import pytest

from pammorph_mj import cli, experiments

from pammorph_mj.output import report

RUN = ("fmc-design", "honeycomb-design")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("runs")
    for exp_id in RUN:
        assert cli.main(["run", exp_id, "--quick", "--out", str(base / exp_id)]) == 0
    return base


def _section(text: str, exp_id: str) -> str:
    start = text.index(f"\n## {exp_id}\n")
    nxt = text.find("\n## ", start + 1)
    return text[start: nxt if nxt > 0 else len(text)]


def test_report_has_each_run_with_figures_images_notes_and_recording(runs):
    path = report.write_report(experiments.catalogue(), runs)
    assert path == runs / "index.md"
    text = path.read_text()
    for exp_id in RUN:
        exp = experiments.get(exp_id)
        sec = _section(text, exp_id)
        assert exp.thesis in sec and exp.title in sec
        summary = json.loads((runs / exp_id / "summary.json").read_text())
        images = re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", sec)
        assert sorted(images) == sorted(f"{exp_id}/{p.name}" for p in (runs / exp_id).glob("*.png"))
        assert images and all((runs / img).is_file() for img in images)
        assert f"({exp_id}/recording.rrd)" in sec and (runs / exp_id / "recording.rrd").is_file()
        for note in summary["notes"]:
            assert note in sec
    fmc = _section(text, "fmc-design")
    assert "- **matrix_modulus_kpa**: 330" in fmc
    # A dict of dicts becomes a table: E2/Em of the debonded model at 10 deg, 4 significant digits.
    e2 = json.loads((runs / "fmc-design" / "summary.json").read_text())["e2_over_em"]["eq27"]["10"]
    assert re.search(r"\| eq27 \| [^|]+ \| " + re.escape(f"{e2:.4g}") + r" \|", fmc)
    honey = _section(text, "honeycomb-design")
    strain = json.loads((runs / "honeycomb-design" / "summary.json").read_text())["min_valid_angle_deg"]
    assert f"- **min_valid_angle_deg**: {strain:.4g}" in honey
    assert "| angle_deg | e1_over_e0 |" in honey  # a short list of dicts as a table


def test_missing_runs_are_listed_not_raised(runs):
    text = report.write_report(experiments.catalogue(), runs).read_text()
    missing = [e for e in experiments.catalogue() if e not in RUN]
    assert missing
    for exp_id in missing:
        assert f"| {exp_id} |" in text and "Not run" in _section(text, exp_id)
    assert text.count("**missing**") == len(missing)
    assert f"{len(RUN)} of {len(experiments.catalogue())} experiments" in text


def test_empty_folder_and_long_values(tmp_path):
    text = report.write_report(experiments.catalogue(), tmp_path / "nothing").read_text()
    assert text.count("**missing**") == len(experiments.catalogue())
    lines = report.summary_markdown({"experiment": "x", "notes": ["n"], "curve": list(range(50)),
                                     "pair": [1.0, 2.5], "cases": [{"a": i} for i in range(40)],
                                     "flag": True, "bad": None})
    assert lines == ["- **curve**: list of 50 values, see summary.json", "- **pair**: [1, 2.5]",
                     "- **cases**: 40 entries, see summary.json", "- **flag**: yes", "- **bad**: n/a"]


def test_report_is_deterministic_and_links_sweeps(runs, tmp_path):
    from pammorph_mj import sweep
    sweep.run_sweep("fmc-design", {"n_angles": [5, 7]}, quick=True, out_dir=runs / "sweep-fmc-design",
                    executor="serial", metrics=["matrix_modulus_kpa"])
    first = report.write_report(experiments.catalogue(), runs).read_text()
    assert "- sweep-fmc-design: 2 points, [sweep.csv](sweep-fmc-design/sweep.csv)" in first
    assert report.write_report(experiments.catalogue(), runs).read_text() == first
