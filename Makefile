# Two commands do all the set-up on a fresh machine: `make demo` and `make test`.
VENV    ?= .venv
PYTHON  ?= python3
PY      := $(VENV)/bin/python
STAMP   := $(VENV)/.installed

JS       := tests/js
JS_STAMP := $(JS)/node_modules/.installed

.PHONY: demo test lint format bench clean sysdeps jsdeps cesiumdeps chromium terrain-picture

# open3d needs libusb-1.0 at import time; fresh Debian machines lack it (we run as root there).
sysdeps:
	@if ! ldconfig -p 2>/dev/null | grep -q 'libusb-1.0.so.0'; then \
	  echo "installing libusb-1.0-0 (needed by open3d)"; \
	  if [ "$$(id -u)" = 0 ]; then SUDO=; else SUDO=sudo; fi; \
	  $$SUDO apt-get update -qq && $$SUDO apt-get install -y -qq libusb-1.0-0 >/dev/null; \
	fi

$(STAMP): pyproject.toml src/surfopt/warmup.py
	@$(MAKE) --no-print-directory sysdeps
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ".[test]"
	@# Compile every numba kernel into the package (surfopt/engine/jit_cache.py) now, so the
	@# first conversion starts fast whatever NUMBA_CACHE_DIR says.
	$(PY) -m surfopt.warmup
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

lint: $(STAMP)
	$(VENV)/bin/ruff check src tests data_gen benchmarks
	$(VENV)/bin/ruff format --check src tests data_gen benchmarks

format: $(STAMP)
	$(VENV)/bin/ruff check --fix src tests data_gen benchmarks
	$(VENV)/bin/ruff format src tests data_gen benchmarks

bench: $(STAMP)
	for b in benchmarks/bench_*.py; do $(PY) $$b || exit 1; done

clean:
	rm -rf $(VENV) demo_out .pytest_cache $(JS)/node_modules tests/cesium/node_modules
