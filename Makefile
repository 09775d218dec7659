# Every target creates or reuses .venv from pyproject.toml, pinned by constraints.txt.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test bench golden clean

$(STAMP): pyproject.toml constraints.txt native/CMakeLists.txt $(wildcard native/src/*)
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade "pip>=24"
	$(BIN)/python -m pip install -q -c constraints.txt -e ".[dev]"
	touch $(STAMP)

demo: $(STAMP)
	MUJOCO_GL=disable $(BIN)/pammorph run cell-static

test: $(STAMP)
	MUJOCO_GL=disable $(BIN)/python -m pytest -q

bench: $(STAMP)
	MUJOCO_GL=disable $(BIN)/python -m bench.run

# regenerates the golden extension-vs-pressure curves under tests/golden/
golden: $(STAMP)
	MUJOCO_GL=disable $(BIN)/python -m pammorph_mj.golden

clean:
	rm -rf $(VENV) runs
