# Every target creates or reuses .venv from pyproject.toml, pinned by constraints.txt.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test test-browser look chromium bench golden models clean

$(STAMP): pyproject.toml constraints.txt native/CMakeLists.txt $(wildcard native/src/*)
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade "pip>=24"
	$(BIN)/python -m pip install -q -c constraints.txt -e ".[dev]"
	touch $(STAMP)

demo: $(STAMP)
	MUJOCO_GL=disable $(BIN)/pammorph run cell-static

# the whole suite, one worker per core (pytest-xdist: a test file, and the tests of the quick
# recordings, stay on one worker; tests/conftest.py); its browser check (recordings in rerun's
# web viewer) is skipped, with the reason, when no chromium is on PATH
test: $(STAMP)
	MUJOCO_GL=disable $(BIN)/python -m pytest -q -rs -n auto --dist loadgroup

# only the browser check
test-browser: $(STAMP)
	MUJOCO_GL=disable $(BIN)/python -m pytest -q -rs -s -m browser

# Chromium from the system's package manager when none is on PATH (the viewer check needs it)
chromium:
	@command -v chromium >/dev/null || command -v chromium-browser >/dev/null || \
	  { echo "installing chromium (apt-get)"; (apt-get install -y chromium || \
	    (apt-get update && apt-get install -y chromium)) >/dev/null; }

# every quick recording opened in rerun's web viewer in headless Chromium: runs/look/<id>.png
look: $(STAMP) chromium
	MUJOCO_GL=disable $(BIN)/pammorph run all --quick
	$(BIN)/python -m pammorph_mj.look runs --out runs/look

bench: $(STAMP)
	MUJOCO_GL=disable $(BIN)/python -m bench.run

# regenerates the golden extension-vs-pressure curves under tests/golden/
golden: $(STAMP)
	MUJOCO_GL=disable $(BIN)/python -m pammorph_mj.golden

# regenerates mjcf/*/model.xml and scene.xml (the complete models, from the data files) and
# native/README.md's attribute tables (from the plugins' C contracts)
models: $(STAMP)
	MUJOCO_GL=disable $(BIN)/pammorph models

clean:
	rm -rf $(VENV) runs
