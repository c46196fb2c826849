# Set-up and everyday entry points. `make demo` and `make test` do all set-up on a fresh machine.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
SPINUP := $(VENV)/bin/spinup
JOBS   ?= 2
VIEWER := spinup/viewer
VIEWER_JS := $(VIEWER)/dist/viewer.js

.PHONY: install viewer browser demo paper lint test-fast test test-all regress regress-update bench weights weights-keypoints weights-segment weights-style eval-contour clean-store

install: $(STAMP) $(VIEWER_JS)

$(PY):
	@$(PYTHON) -c 'import sys; assert sys.version_info[:2] == (3, 11), "spinup needs Python 3.11 (bpy 5.0.1); found " + sys.version.split()[0]'
	$(PYTHON) -m venv $(VENV)

# Reinstall only when the project's requirements change.
$(STAMP): pyproject.toml | $(PY)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dask,test]'
	@touch $@

# The paper's figures (tasks/figures/), all cached: out/paper/index.html plus one PNG + caption each.
paper: $(STAMP)
	$(SPINUP) make workflows/paper.toml paper -j $(JOBS) --report out/paper/make.json
	$(SPINUP) export workflows/paper.toml out/paper/build paper
	$(PY) -m store out/paper/build/paper/paper_index/* out/paper/  # like cp, never through a symlink
	@echo "figures: $(CURDIR)/out/paper/index.html"

# The report's 3D viewer: three.js from the npm registry at the versions and sha512 integrity hashes of
# package-lock.json (npm ci refuses a tarball that does not match them; no install scripts run), bundled
# by esbuild into one classic script; the bundle's SHA-256 is checked against viewer.sha256 too.
viewer: $(VIEWER_JS)

$(VIEWER_JS): $(VIEWER)/package.json $(VIEWER)/package-lock.json $(VIEWER)/src/viewer.js $(VIEWER)/viewer.sha256
	@command -v npm >/dev/null || { echo "the report's 3D viewer needs Node.js and npm: sudo apt-get install nodejs npm" >&2; exit 1; }
	cd $(VIEWER) && npm ci --ignore-scripts --no-audit --no-fund --loglevel=error && npm run --silent build
	@cd $(VIEWER) && sha256sum --quiet -c viewer.sha256 || { rm -f dist/viewer.js; \
	  echo "$(VIEWER_JS) is not the pinned build (viewer.sha256); after changing src/viewer.js on purpose: cd $(VIEWER) && sha256sum dist/viewer.js > viewer.sha256" >&2; exit 1; }

# The report test opens pages in a real browser: Debian's chromium, installed when missing.
browser:
	@command -v chromium >/dev/null || { [ "$$(id -u)" = 0 ] && apt-get update -qq && apt-get install -y -qq chromium >/dev/null; } \
	  || { echo "the tests need Chromium: sudo apt-get install chromium" >&2; exit 1; }

demo: $(STAMP) $(VIEWER_JS)
	$(SPINUP) make workflows/demo.toml -j $(JOBS)
	$(SPINUP) export workflows/demo.toml out/demo
	$(SPINUP) report workflows/demo.toml out/demo/report
	@echo "animations: $(CURDIR)/out/demo/animations/CHAR/MOTION/CAMERA.gif|.mp4 (every stage: out/demo/<target>/<task>/; store: $(CURDIR)/.spinup)"
	@echo "report (3D viewer, drawings, clips): file://$(CURDIR)/out/demo/report/index.html"

# ruff's pyflakes, isort, bugbear and pyupgrade rules ([tool.ruff] in pyproject.toml), then mypy on spinup/
# and store/ ([tool.mypy]); docs/architecture.md, "Lint".
lint: $(STAMP)
	$(PY) -m ruff check .
	$(PY) -m mypy

# The development tier: tests/unit without the slow and heavy tests (tests/conftest.py, HEAVY); ~3 min here.
test-fast: $(STAMP)
	$(PY) -m pytest -q tests/unit -m "not slow and not heavy"

# The full tier, what CI runs (.ci/run): every test but the slow ones (unit, engine, browser, regress).
test: $(STAMP) $(VIEWER_JS) browser
	$(PY) -m pytest -q -m "not slow"

test-all: $(STAMP) $(VIEWER_JS) browser
	$(PY) -m pytest -q

# Cached regression checks (also part of `make test`): workflows/regress.toml through the engine into
# $(SPINUP_TEST_STORE) (default ~/.cache/spinup/test-store), compared with tests/regress/baseline.json.
regress: $(STAMP)
	$(PY) -m tests.regress.harness -j $(JOBS)

regress-update: $(STAMP)
	$(PY) -m tests.regress.harness -j $(JOBS) --accept

bench: $(STAMP)
	$(PY) -m tests.bench.run
	$(PY) -m tests.bench.animate
	$(PY) -m tests.bench.timing
	$(PY) -m tests.bench.clip
	$(PY) -m tests.bench.temporal
	$(PY) -m tests.bench.framing
	$(PY) -m tests.bench.prepare --json out/bench/prepare.json
	$(PY) -m tests.bench.nets
	$(PY) -m tests.bench.first_clip tests/bench/first_clip_preview.toml
	$(PY) -m tests.bench.first_clip tests/bench/first_clip_default.toml

# Reproduce the shipped contour-detector weights (synthetic data -> train -> evaluate, all cached).
weights: $(STAMP)
	$(SPINUP) make workflows/contour_training.toml -j $(JOBS)
	$(SPINUP) export workflows/contour_training.toml out/contour_training train eval
	cp out/contour_training/train/train_contour/weights.pt tasks/weights/contour_ffc.pt
	cat out/contour_training/eval/eval_contour/metrics.json

# Reproduce the shipped style prior (tasks/weights/style_texture.pt, style_outline.pt): 32 synthetic characters
# through the normal chain, then both U-Nets trained on all their keyframes (workflows/style_prior.toml).
weights-style: $(STAMP)
	$(PY) -m workflows.style_novel -j $(JOBS)

# Reproduce the shipped keypoint-network weights (synth_photos -> train -> evaluate, all cached) and
# pin their digest in tasks/common/shipped.py (prepare's cache key follows it).
weights-keypoints: $(STAMP)
	SPINUP_THREADS=$${SPINUP_THREADS:-1} $(SPINUP) make workflows/keypoint_training.toml -j $(JOBS)
	$(SPINUP) export workflows/keypoint_training.toml out/keypoint_training train eval
	cp out/keypoint_training/train/train_keypoints/weights.pt tasks/weights/keypoints.pt
	$(PY) -m tasks.common.shipped keypoints.pt
	cat out/keypoint_training/eval/eval_keypoints/metrics.json | head -c 4000

# Reproduce the shipped segmentation-network weights (synth_photos -> train -> evaluate, all cached; the
# data chunks are the keypoint training's) and pin their digest in tasks/common/shipped.py.
weights-segment: $(STAMP)
	SPINUP_THREADS=$${SPINUP_THREADS:-1} $(SPINUP) make workflows/segment_training.toml -j $(JOBS)
	$(SPINUP) export workflows/segment_training.toml out/segment_training train eval
	cp out/segment_training/train/train_segment/weights.pt tasks/weights/segment_net.pt
	$(PY) -m tasks.common.shipped segment_net.pt
	cat out/segment_training/eval/eval_segment/metrics.json | head -c 6000

eval-contour: $(STAMP)
	$(SPINUP) eval contour --seeds 100000:100064 --json out/eval/contour.json

clean-store:
	rm -rf .spinup out
