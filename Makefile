# Two commands do all the set-up on a fresh machine: `make demo` and `make test`.
VENV    ?= .venv
PYTHON  ?= python3
PY      := $(VENV)/bin/python
STAMP   := $(VENV)/.installed
DEBUG   := .debug-build
# The engine's tests, run once more against the kernels compiled with bounds checks.
DEBUG_TESTS ?= tests/test_engine.py tests/test_greedy.py tests/test_ddt.py tests/test_evaluation.py \
  tests/test_ties.py tests/test_ruin.py

JS       := tests/js
JS_STAMP := $(JS)/node_modules/.installed

.PHONY: install demo test test-debug lint format bench clean sysdeps jsdeps cesiumdeps chromium \
  terrain-picture docs pictures

# A bare `make` sets up the venv (the first rule below would otherwise be sysdeps alone).
.DEFAULT_GOAL := install
install: $(STAMP)

# open3d needs libusb-1.0 at import time; fresh Debian machines lack it (we run as root there).
sysdeps:
	@if ! ldconfig -p 2>/dev/null | grep -q 'libusb-1.0.so.0'; then \
	  echo "installing libusb-1.0-0 (needed by open3d)"; \
	  if [ "$$(id -u)" = 0 ]; then SUDO=; else SUDO=sudo; fi; \
	  $$SUDO apt-get update -qq && $$SUDO apt-get install -y -qq libusb-1.0-0 >/dev/null; \
	fi

# The build tools are the venv's own; meson records cython's full path, so the rebuild an
# import makes after an edit finds it without an activated venv.
BUILD_ENV := PATH="$(CURDIR)/$(VENV)/bin:$$PATH" CYTHON="$(CURDIR)/$(VENV)/bin/cython"

# An editable install: the package build compiles the Cython kernels once (build/), and an
# import after an edit recompiles only the module that changed.
$(STAMP): pyproject.toml meson.build meson.options
	@$(MAKE) --no-print-directory sysdeps
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q "meson-python>=0.15" "meson>=1.1" ninja patchelf "Cython>=3.0.8" "numpy>=2.0"
	$(BUILD_ENV) $(PY) -m pip install -q --no-build-isolation -Cbuild-dir=build/release \
	  -e ".[test,docs]"
	@touch $@

demo: $(STAMP)
	$(VENV)/bin/surfopt demo -o demo_out

# The programs the export tests open our glTF in (three.js's GLTFLoader, the Khronos validator),
# exactly as pinned in tests/js/package-lock.json. Without Node those tests skip.
$(JS_STAMP): $(JS)/package.json $(JS)/package-lock.json
	@if command -v npm >/dev/null 2>&1; then \
	  cd $(JS) && npm ci --no-audit --no-fund --loglevel=error && touch node_modules/.installed; \
	else \
	  echo "npm not found: the glTF client tests (tests/test_export_clients.py) will skip"; \
	fi

jsdeps: $(JS_STAMP)

# CesiumJS itself (tests/cesium/package-lock.json) for the terrain tileset tests, and Debian's
# chromium for the rendered screenshot (docs/img/terrain.png, `make terrain-picture`).
CESIUM_STAMP := tests/cesium/node_modules/.installed
$(CESIUM_STAMP): tests/cesium/package.json tests/cesium/package-lock.json
	@if command -v npm >/dev/null 2>&1; then \
	  cd tests/cesium && npm ci --no-audit --no-fund --loglevel=error && touch node_modules/.installed; \
	else \
	  echo "npm not found: the CesiumJS terrain tests (tests/test_terrain.py) will skip"; \
	fi

cesiumdeps: $(CESIUM_STAMP)

chromium:
	@command -v chromium >/dev/null 2>&1 || { \
	  if [ "$$(id -u)" = 0 ]; then SUDO=; else SUDO=sudo; fi; \
	  $$SUDO apt-get update -qq && $$SUDO apt-get install -y -qq chromium >/dev/null; }

terrain-picture: $(STAMP) $(CESIUM_STAMP) chromium
	$(PY) tests/cesium/render.py docs/img/terrain.png

test: $(STAMP) $(JS_STAMP) $(CESIUM_STAMP)
	$(VENV)/bin/pytest -q
	@$(MAKE) --no-print-directory test-debug
	@$(MAKE) --no-print-directory docs

# The manual (docs/): Sphinx with the markdown pages, the API from the numpydoc docstrings and
# the CLI from click, into docs/_build/html. Warnings are errors; nothing is fetched while it
# builds. The `docs` extra of pyproject.toml holds its packages (installed with the rest).
docs: $(STAMP)
	rm -rf docs/_build
	$(VENV)/bin/sphinx-build -W --keep-going -q -b html docs docs/_build/html
	@echo "the manual: docs/_build/html/index.html"

# The manual's and the README's pictures (docs/img/), rebuilt from the code; not part of
# `make test` (a minute or two of meshing). The PNGs are committed.
pictures: $(STAMP)
	$(PY) docs/make_pictures.py docs/img

# The same package built with boundscheck/wraparound/initializedcheck on, installed into
# $(DEBUG)/ and imported from there instead of the editable build.
test-debug: $(STAMP)
	rm -rf $(DEBUG)
	$(BUILD_ENV) $(PY) -m pip install -q --no-deps --no-build-isolation --target $(DEBUG) \
	  -Cbuild-dir=build/debug -Csetup-args=-Ddebug-checks=true .
	MESONPY_EDITABLE_SKIP=$(CURDIR)/build/release PYTHONPATH=$(CURDIR)/$(DEBUG) \
	  SURFOPT_EXPECT_DEBUG_BUILD=1 $(VENV)/bin/pytest -q -p no:cacheprovider \
	  -W error::pytest.PytestUnraisableExceptionWarning tests/test_build.py $(DEBUG_TESTS)

lint: $(STAMP)
	$(VENV)/bin/ruff check src tests data_gen benchmarks docs/*.py
	$(VENV)/bin/ruff format --check src tests data_gen benchmarks docs/*.py

format: $(STAMP)
	$(VENV)/bin/ruff check --fix src tests data_gen benchmarks docs/*.py
	$(VENV)/bin/ruff format src tests data_gen benchmarks docs/*.py

bench: $(STAMP)
	for b in benchmarks/bench_*.py; do $(PY) $$b || exit 1; done

clean:
	rm -rf $(VENV) $(DEBUG) build demo_out .pytest_cache docs/_build $(JS)/node_modules \
	  tests/cesium/node_modules
