# `make demo` and `make test` set everything up in .venv on a fresh machine (see README.md).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
export OMP_NUM_THREADS := 1
export OPENBLAS_NUM_THREADS := 1
export MKL_NUM_THREADS := 1
export MUJOCO_GL ?= egl

# the main job: the mixture task with a (simulated) person helping, in MuJoCo, headless, held to real time
# and published on the bus so it can be watched live (`bt-runtime monitor` or `bt-runtime view`)
DEMO_TREE ?= trees/prepare_mixture_hrc.yaml
DEMO_ARGS ?= --seed 1 --log runs/demo.jsonl --publish --realtime

.PHONY: setup demo test test-fast lint docs skill-tables results bench clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

setup: $(STAMP)

demo: setup
	$(BIN)/bt-runtime run $(DEMO_TREE) $(DEMO_ARGS)

test: setup
	$(BIN)/python -m pytest

# the inner loop: every test but those marked slow, two at a time (pytest-xdist; see CONTRIBUTING.md)
test-fast: setup
	$(BIN)/python -m pytest -m "not slow" -n 2

lint: setup
	$(BIN)/ruff check .
	$(BIN)/lint-imports
	$(BIN)/mypy

docs: setup
	$(BIN)/bt-runtime nodes --format markdown > docs/nodes.md.tmp && mv docs/nodes.md.tmp docs/nodes.md
	$(BIN)/bt-runtime schema --out docs/tree.schema.json

# the leave-one-out tables of docs/skills.md
skill-tables: setup
	for s in pick pick_side pick_side_glass place pour; do $(BIN)/bt-runtime evaluate-skill $$s --demos data/demos/$$s --methods bc,dmp,gmm --markdown docs/skills.md || exit 1; done
	$(BIN)/bt-runtime evaluate-skill shake --demos data/demos/shake --methods rhythmic,replay,dmp --markdown docs/skills.md

# the thesis' Tables 5.2 to 5.8 beside ours (docs/results.md)
results: setup
	$(BIN)/bt-runtime evaluate-skill --thesis-tables --markdown docs/results.md
	$(BIN)/bt-runtime eval-thesis --markdown docs/results.md

bench: setup
	for b in bench/*.py; do echo "== $$b"; $(BIN)/python $$b || exit 1; done

clean:
	rm -rf $(VENV) runs .pytest_cache
