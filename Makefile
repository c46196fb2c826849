# Set-up and everyday entry points. `make demo` and `make test` do all set-up on a fresh machine.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
SPINUP := $(VENV)/bin/spinup
JOBS   ?= 2

.PHONY: install demo test test-all bench weights eval-contour clean-store

install: $(STAMP)

$(PY):
	@$(PYTHON) -c 'import sys; assert sys.version_info[:2] == (3, 11), "spinup needs Python 3.11 (bpy 5.0.1); found " + sys.version.split()[0]'
	$(PYTHON) -m venv $(VENV)

# Reinstall only when the project's requirements change.
$(STAMP): pyproject.toml | $(PY)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dask,test]'
	@touch $@

demo: $(STAMP)
	$(SPINUP) make workflows/demo.toml -j $(JOBS)
	$(SPINUP) export workflows/demo.toml out/demo
	@echo "animations: $(CURDIR)/out/demo/animations/ (every stage: out/demo/<target>/<task>/; store: $(CURDIR)/.spinup)"

test: $(STAMP)
	$(PY) -m pytest -q -m "not slow"

test-all: $(STAMP)
	$(PY) -m pytest -q

bench: $(STAMP)
	$(PY) -m tests.bench.run
	$(PY) -m tests.bench.animate

# Reproduce the shipped contour-detector weights (synthetic data -> train -> evaluate, all cached).
weights: $(STAMP)
	$(SPINUP) make workflows/contour_training.toml -j $(JOBS)
	$(SPINUP) export workflows/contour_training.toml out/contour_training train eval
	cp out/contour_training/train/train_contour/weights.pt tasks/weights/contour_ffc.pt
	cat out/contour_training/eval/eval_contour/metrics.json

eval-contour: $(STAMP)
	$(SPINUP) eval contour --seeds 100000:100064 --json out/eval/contour.json

clean-store:
	rm -rf .spinup out
