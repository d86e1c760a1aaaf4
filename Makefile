# Two commands do everything on a fresh machine:
#   make demo   - the main job (bootstraps .venv first)
#   make test   - ruff, mypy, pytest (bootstraps .venv first)
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
# two set-ups: the demo's (no compiler, about a minute) and everything (campaigns, ROS 2, peers, dev)
DEMO_STAMP := $(VENV)/.installed-demo
STAMP := $(VENV)/.installed-full
ROS2_STAMP := $(VENV)/.installed-ros2
PIP := $(BIN)/python -m pip install --progress-bar off --disable-pip-version-check
# uv installs the packages (the same versions from constraints.txt as pip, in a third of the time;
# compiled to bytecode as pip does); pip installs uv itself, and takes over if uv cannot run here
UV_VERSION := 0.13.15
DEMO_REQS := -e '.[sim,logs]' -c constraints.txt
FULL_REQS := -e '.[sim,logs,campaign,ros2,ros2-build,dev]' -c constraints.txt
INSTALL = $(BIN)/uv pip install --quiet --compile-bytecode --python $(BIN)/python $(1) || { echo "== uv failed: installing with pip"; $(PIP) $(1); }
OUT ?= demo-output

.PHONY: demo test ros2 lint typecheck pytest bench benchmark figures verify-docs lock clean

$(DEMO_STAMP): pyproject.toml constraints.txt
	@echo "== setting up $(VENV) for the demo: numpy, scipy, numba, matplotlib, MuJoCo, MCAP (pinned in constraints.txt)"
	$(PY) -m venv $(VENV)
	$(PIP) --quiet uv==$(UV_VERSION)
	$(call INSTALL,$(DEMO_REQS))
	touch $@

$(STAMP): $(DEMO_STAMP)
	@echo "== adding Dask, the ROS 2 wheels, the third-party peers and the dev tools (pinned in constraints.txt)"
	$(call INSTALL,$(FULL_REQS))
	touch $@

# pegtube's ROS 2 action type, built with cmake and a C/C++ compiler (only what uses ROS 2 needs it)
$(ROS2_STAMP): $(STAMP) ros2/pegtube_interfaces/CMakeLists.txt ros2/pegtube_interfaces/action/Insert.action
	@echo "== building the ROS 2 action type pegtube_interfaces"
	bash scripts/build_ros2_interfaces.sh $(VENV)
	touch $@

ros2: $(ROS2_STAMP)

demo: $(DEMO_STAMP)
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python -m pegtube.demo --out $(OUT)

test: $(ROS2_STAMP)
	$(BIN)/ruff check src tests benchmarks scripts
	$(BIN)/mypy
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python -m pytest -q -n 3 --dist loadgroup

figures: $(STAMP)
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python scripts/docs_figures.py

bench: $(STAMP)
	for f in benchmarks/bench_*.py; do $(BIN)/python $$f || exit 1; done

# the public benchmark (docs/benchmark.md): runs what its campaign files lack, then rewrites the page
benchmark: $(STAMP)
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python benchmarks/public_benchmark.py

# replays 5 rows of every stored campaign in docs/ on this environment and prints what reproduces
verify-docs: $(STAMP)
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python scripts/verify_docs.py

# re-resolves pyproject.toml's ranges into constraints.txt (then: make verify-docs)
lock: $(STAMP)
	$(BIN)/python scripts/lock.py

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache .mypy_cache .ruff_cache
