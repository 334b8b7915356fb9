# objnav-jax: two commands.
#   make demo   - evaluate the best offline method on the built-in simulator
#   make test   - run the whole test suite
# Both create .venv in the repo root when it is absent: demo installs objnav-jax[models],
# test objnav-jax[all] (pyproject.toml lists what each extra brings).
# Optional, for the habitat backend:
#   make install-habitat HABITAT_WHEEL=path/to/habitat_sim-*.whl
#               - install a habitat-sim wheel into .venv (build one with scripts/build_habitat_sim.sh)
#                 and check that habitat_sim imports
#
# torch: TORCH_SPEC pins the CPU build that installs without a multi-GB CUDA download.
# With a GPU:  make demo TORCH_SPEC='torch==2.13.0 --index-url https://download.pytorch.org/whl/cu128'
PYTHON ?= python3
VENV ?= .venv
TORCH_SPEC ?= torch==2.13.0
PY := $(VENV)/bin/python
PIP := $(VENV)/bin/pip
export HF_HUB_OFFLINE := 1
export TRANSFORMERS_OFFLINE := 1
export TOKENIZERS_PARALLELISM := false
# one intra-op thread per process: on 2 cores torch's default (2 threads) ran the small
# embedding batches ~10x slower than 1 thread (models/embedder); override for big machines
OMP_NUM_THREADS ?= 1
export OMP_NUM_THREADS

.PHONY: demo test install install-dev install-habitat bench table clean

$(VENV)/.installed: pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PIP) install -q --upgrade pip
	$(PIP) install -q $(TORCH_SPEC)
	$(PIP) install -q -e '.[models]'
	touch $@

$(VENV)/.installed-dev: $(VENV)/.installed
	$(PIP) install -q -e '.[all]'
	touch $@

install: $(VENV)/.installed
install-dev: $(VENV)/.installed-dev

HABITAT_WHEEL ?=
install-habitat: $(VENV)/.installed
	@test -n "$(HABITAT_WHEEL)" || { echo "install-habitat: set HABITAT_WHEEL=path/to/habitat_sim-*.whl (build one with scripts/build_habitat_sim.sh)" >&2; exit 2; }
	@test -f "$(HABITAT_WHEEL)" || { echo "install-habitat: HABITAT_WHEEL=$(HABITAT_WHEEL) is not a file" >&2; exit 2; }
	$(PIP) install -q "$(HABITAT_WHEEL)"
	$(PY) -c "import habitat_sim; print('habitat-sim', habitat_sim.__version__, 'imports')"

demo: $(VENV)/.installed  # a fresh run each time: runs/demo is the demo's own folder, replaced
	rm -rf runs/demo
	$(PY) -m objnav_jax eval --config configs/demo.yaml --out runs/demo

test: $(VENV)/.installed-dev
	$(PY) -m pytest -q tests

bench: $(VENV)/.installed-dev
	$(PY) scripts/bench_sim.py --json results/bench_sim.json
	$(PY) scripts/bench_maps.py --json results/bench_maps.json

clean:
	rm -rf runs .pytest_cache
