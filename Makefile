# `make test` is the README's test command and what .ci/run calls.
PY ?= python3

.PHONY: install test lint
install:
	@command -v chromium >/dev/null 2>&1 || { \
	  if [ "$$(id -u)" = 0 ]; then apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium; \
	  else echo "Debian's chromium is needed for the browser tests: sudo apt-get install chromium"; exit 1; fi; }
	$(PY) -m pip install -q -e '.[test]'

lint:
	$(PY) -m ruff check sim learner server tests
	$(PY) -m ruff format --check sim learner server tests
	$(PY) -m mypy

test: install lint
	$(PY) -m pytest -q
