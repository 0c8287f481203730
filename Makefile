# `make demo` and `make test` each create .venv when missing, install the project into it with
# every extra (re-installing when pyproject.toml or constraints.txt changes), then run the main
# job / the test suite. constraints.txt pins this machine's CPU torch wheel without forcing it
# on users.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test chromium lint bench

$(STAMP): pyproject.toml constraints.txt
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c constraints.txt -e '.[all,dev]'
	touch $(STAMP)

# tests/sdrl/test_browser.py drives Debian's Chromium; as root it is installed here, otherwise
# the test fails saying how to install it.
chromium:
	@if command -v chromium > /dev/null; then \
		true; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get > /dev/null; then \
		apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y chromium; \
	else \
		echo "chromium not found: the browser test will fail; install it with" \
			"'sudo apt-get install chromium' (Debian) and run make test again"; \
	fi

demo: $(STAMP)
	$(PY) -m sdrl.train

# Tests draw figures without a display.
test: export MPLBACKEND = Agg
test: $(STAMP) chromium
	$(VENV)/bin/rerun analytics disable > /dev/null
	$(PY) -m pytest -q

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/mypy

bench: $(STAMP)
	$(PY) tools/bench.py env
