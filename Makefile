# make demo: create .venv, install, start the app and print its URL.
# make test: create .venv, install, lint, run every test (CI runs this): without a browser on 2 workers, then the browser's.
# make test-fast: lint and the tests without closed-loop runs or the browser (about a minute).
# make soak: the app with 3 browser tabs for SOAK_S seconds (default 30 minutes): soak/soak.csv, soak.png.
# make corpus: every bad input of tests/bad_input_cases.py, counted (clear, accepted, traceback, hang, leftover).
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

SOAK_S ?= 1800

.PHONY: demo test test-fast lint bench install browser clean soak corpus

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip

$(STAMP): $(PY) pyproject.toml
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

install: $(STAMP)

# Debian's chromium for the browser tests (playwright cannot download browsers here).
browser:
	@if [ ! -x /usr/bin/chromium ] && [ "$$(id -u)" = "0" ]; then \
		echo "installing Debian's chromium for the browser tests"; \
		apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; \
	fi

# the warm-up compiles the numba kernels once (a few seconds when numba's cache holds them), so the page
# never waits for a compilation
demo: $(STAMP)
	$(VENV)/bin/evservo warmup
	$(VENV)/bin/evservo app --host 127.0.0.1 --port 8080

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

# the tests without a browser on both cores, a module to a worker (its fixtures run once); then the
# browser tests alone, as a user's machine runs the app and chromium's software WebGL
test: lint browser
	$(PY) -m pytest -q -n 2 --dist loadscope -m "not browser"
	$(PY) -m pytest -q -m browser

test-fast: lint
	$(PY) -m pytest -q -m "not slow and not browser"

soak: $(STAMP) browser
	$(PY) scripts/soak.py --duration $(SOAK_S) --tabs 3 --sample-s 30 --out soak

corpus: $(STAMP)
	$(PY) tests/bad_inputs.py --json corpus.json

bench: $(STAMP)
	$(VENV)/bin/evservo bench all

clean:
	rm -rf $(VENV) .pytest_cache build *.egg-info
