# Two commands do everything on a fresh machine:
#   make demo   - the main job (bootstraps .venv first)
#   make test   - ruff, mypy, pytest (bootstraps .venv first)
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
OUT ?= demo-output

.PHONY: demo test lint typecheck pytest bench benchmark figures verify-docs lock clean

$(STAMP): pyproject.toml constraints.txt
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[sim,campaign,ros2,ros2-build,dev]' -c constraints.txt
	bash scripts/build_ros2_interfaces.sh $(VENV)
	touch $(STAMP)

demo: $(STAMP)
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python -m pegtube.demo --out $(OUT)

test: $(STAMP)
	$(BIN)/ruff check src tests benchmarks scripts
	$(BIN)/mypy
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python -m pytest -q -n 2 --dist loadgroup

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
