# Two entry points for a fresh machine (see README):
#   make demo   set everything up, then run the main job on built-in defaults
#   make test   set everything up, then run the full test suite
# Both create .venv in the repository root and install only what is missing.

VENV   := .venv
PY     := $(VENV)/bin/python
PIP    := $(PY) -m pip --disable-pip-version-check
LOG    := setup.log
STEP   := bash .ci/step.sh $(LOG)
STAMP  := $(VENV)/.egoman-installed
OUT    := out

.PHONY: setup demo test lint bench clean

setup: $(STAMP)

$(STAMP): pyproject.toml Makefile
	@: > $(LOG)
	@$(STEP) "system packages" bash .ci/system-packages.sh
	@$(STEP) "virtual environment $(VENV)" sh -c 'test -x $(PY) || python3 -m venv $(VENV)'
	@$(STEP) "pip" $(PIP) install --upgrade pip
	@$(STEP) "egoman-robot and its dependencies" $(PIP) install -e ".[test]"
	@# robosuite's metadata pins an old mink (and numpy<2); we only use its MJCF assets.
	@$(STEP) "robosuite and lerobot (without their pins)" $(PIP) install --no-deps "robosuite==1.5.2" "lerobot==0.4.4"
	@# torch's CUDA build brings triton; importing it after MuJoCo made its EGL context segfaults,
	@# and on the CPU torch does not need it.
	@$(STEP) "triton removed" $(PIP) uninstall --yes triton
	@touch $(STAMP)
	@echo "set up in $(VENV) (the set-up log: $(LOG))"

demo: setup
	@$(VENV)/bin/egoman-robot retarget --intent "open cabinet" --out $(OUT)/open_cabinet --rerun $(OUT)/open_cabinet.rrd

test: setup lint
	@$(PY) -m pytest -q

lint: setup
	@printf 'ruff: ' && $(PY) -m ruff check egoman_robot policies sim_eval tests tools
	@printf 'mypy: ' && $(PY) -m mypy

bench: setup
	$(PY) sim_eval/benchmarks/bench_all.py

clean:
	rm -rf $(OUT) .pytest_cache .mypy_cache .ruff_cache
