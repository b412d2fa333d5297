# guapo_robosuite: set-up, demo, tests and benchmarks. Everything runs in a local venv (.venv).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
# headless rendering through EGL (Mesa llvmpipe on CPU-only machines)
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl

.PHONY: install demo test test-slow test-durations lint bench clean

install: $(VENV)/.installed

# The venv is made by the standard library's venv and filled by uv, installed into it from the package index: uv resolves the same pins as pip and installs them several times faster (a fresh install here:
# about 35 s against 3 min). uv does not read pip's configuration, so pip's find-links (where a machine keeps local
# wheels, such as the CPU torch wheel) are passed on; `make install INSTALLER=pip` uses pip throughout instead.
# Both write the installed modules' bytecode (pip by default, uv with --compile-bytecode), and compileall writes the
# package's and the tests': where PYTHONDONTWRITEBYTECODE is set, as on these machines, no process would cache it,
# and each of the suite's processes would compile torch, robosuite and SB3 from source again (about 5 s each).
# torch is pinned to the CPU wheel this kind of machine keeps on disk; an unpinned torch would pull a
# multi-GB CUDA build. robosuite depends on opencv-python (GUI build); it and opencv-python-headless
# share the cv2 package folder, so the GUI wheel is removed and the headless one reinstalled over it.
# The ray extra (about 0.4 GB) is installed so that tests/test_study_ray.py runs in `make test`.
INSTALLER ?= uv
ifeq ($(INSTALLER),uv)
# (pip's configuration is read once, on first use: `pip config list` takes about a second)
FIND_LINKS = $(eval FIND_LINKS := $$(foreach d,$$(sort $$(shell $(PYTHON) -m pip config list 2>/dev/null | sed -n "s/.*find-links='\(.*\)'/\1/p")),--find-links $$(d)))$(FIND_LINKS)
PIP_INSTALL = $(BIN)/uv pip install -q --compile-bytecode --python $(BIN)/python $(FIND_LINKS)
PIP_UNINSTALL = $(BIN)/uv pip uninstall -q --python $(BIN)/python
REINSTALL = --reinstall
# the venv without ensurepip's copy of pip (about 5 s), uv put into it by the system's pip, and pip then by uv (so the
# venv has pip, as a user expects); where the system's pip cannot install into another environment (pip < 22.3, or
# no pip), the standard venv with pip is made instead and installs uv itself
MAKE_VENV = { { $(PYTHON) -m venv --without-pip $(VENV) && $(PYTHON) -m pip --python $(BIN)/python install -q uv; } \
	|| { $(PYTHON) -m venv --clear $(VENV) && $(BIN)/pip install -q uv; }; } && $(PIP_INSTALL) pip
else
MAKE_VENV = $(PYTHON) -m venv $(VENV) && $(BIN)/pip install -q --upgrade pip
PIP_INSTALL = $(BIN)/pip install -q
PIP_UNINSTALL = $(BIN)/pip uninstall -y -q
REINSTALL = --force-reinstall
endif

$(VENV)/.installed: setup.cfg pyproject.toml
	$(MAKE_VENV)
	$(PIP_INSTALL) torch==2.13.0
	$(PIP_INSTALL) -e ".[dev,ray]"
	$(PIP_UNINSTALL) opencv-python || true
	$(PIP_INSTALL) $(REINSTALL) --no-deps "opencv-python-headless==$$($(BIN)/python -c 'import importlib.metadata as m; print(m.version("opencv-python-headless"))')"
	$(BIN)/python -m compileall -q guapo_robosuite guapo_robosuite_cli tests
	$(BIN)/python -c "import cv2, numpy as np; ok, _ = cv2.imencode('.png', np.zeros((4, 4, 3), np.uint8)); assert ok; print('cv2', cv2.__version__, 'headless OK')"
	touch $@

# the quick study: all seven methods (scripted baselines, SAC, Residual, GUAPO) on a small budget, ~10 min
demo: install
	$(BIN)/guapo reproduce --preset quick --seeds 1 --out runs/reproduce-quick
	cat runs/reproduce-quick/table.md

RUFF = $(BIN)/ruff check guapo_robosuite guapo_robosuite_cli tests
MYPY = $(BIN)/mypy guapo_robosuite guapo_robosuite_cli

lint: install
	$(RUFF)
	$(MYPY)

# pytest runs the tests not marked slow on 2 pytest-xdist workers (addopts in pyproject.toml; the session's tiny
# study is made once for both, tests/conftest.py). `pytest -n 0` runs them in one process, `pytest -m slow` the slow ones.
# mypy (one process, about 25 s from the empty cache of a fresh clone) runs beside pytest rather than before it; its
# report is printed after pytest's, and the target fails if ruff, mypy or pytest does. PYTEST_ARGS go to pytest.
test: install
	$(RUFF)
	@log=$$(mktemp); $(MYPY) >$$log 2>&1 & mypy=$$!; \
	$(BIN)/pytest $(PYTEST_ARGS); tests=$$?; wait $$mypy; types=$$?; echo "$(MYPY)"; cat $$log; rm -f $$log; \
	test $$tests -eq 0 -a $$types -eq 0

# the tests marked slow, left out of `make test`: GUAPO learns to insert (tests/test_training.py, 12 iterations), the
# five arms' 30-trial MB-Perfect (tests/test_robots.py) and the workers of a SIGKILLed study (tests/test_fault_train.py)
test-slow: install
	$(BIN)/pytest -m slow -n 0

# measure each test's duration again, on both workers, into the file by which tests/scheduling.py orders the suite
test-durations: install
	$(BIN)/pytest --record-durations tests/durations.json

bench: install
	$(BIN)/guapo dev bench env --json runs/bench/env.json --force

clean:
	rm -rf $(VENV) runs .pytest_cache .mypy_cache .ruff_cache
