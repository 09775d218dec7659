"""Shared fixtures, and one hypothesis profile for the whole suite.

Hypothesis runs derandomized: the same examples every run, so CI is deterministic like the
rest of the project (the property tests still explore hundreds of inputs; an input they once
found failing is kept as a parametrised case where it mattered).
"""

import pytest
from hypothesis import settings

settings.register_profile("pammorph", derandomize=True, database=None)
settings.load_profile("pammorph")


@pytest.fixture(scope="session")
def quick_recordings(tmp_path_factory):
    """Every experiment of the catalogue run with ``--quick`` and written out once per session:
    id -> (ExperimentResult, its output folder with ``recording.rrd``)."""
    from pammorph_mj import experiments
    from pammorph_mj.output import recording

    root = tmp_path_factory.mktemp("quick_runs")
    out = {}
    for exp in experiments.catalogue().values():
        result = exp.run(quick=True)
        recording.write_all(result, root / exp.id)
        out[exp.id] = (result, root / exp.id)
    return out


def pytest_collection_modifyitems(config, items):
    """Under ``make test`` (``-n auto --dist loadgroup``) a whole test file runs on one worker, so
    a module's fixtures are built once; every test of the session fixture ``quick_recordings``
    shares one worker too, so the quick runs are made once. Those tests, the longest group, are
    collected first, so a worker starts on them while the others share the rest."""
    for item in items:
        group = "quick_recordings" if "quick_recordings" in item.fixturenames else item.nodeid.split("::")[0]
        item.add_marker(pytest.mark.xdist_group(group))
    items.sort(key=lambda item: "quick_recordings" not in item.fixturenames)   # stable: file order kept
