# `make test` is the README's test command and what .ci/run calls.
PY ?= python3
#: Debian's packages of the firmware build and the simulated board (server/arduino/)
FIRMWARE_DEBS := gcc-avr avr-libc arduino-core-avr simavr libsimavr-dev

.PHONY: install firmware test lint
install:
	@command -v chromium >/dev/null 2>&1 || { \
	  if [ "$$(id -u)" = 0 ]; then apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium; \
	  else echo "Debian's chromium is needed for the browser tests: sudo apt-get install chromium"; exit 1; fi; }
	@missing=$$(for p in $(FIRMWARE_DEBS); do \
	  dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q 'ok installed' || echo $$p; done); \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = 0 ]; then apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing; \
	  else echo "Debian's $$missing are needed for the firmware tests: sudo apt-get install $$missing"; exit 1; fi; fi
	$(MAKE) firmware
	$(PY) -m pip install -q -e '.[test,sweep]'

# the RC reader sketch for the ATmega328P and the simulated board that runs it
firmware:
	$(MAKE) -s -C server/arduino

lint:
	$(PY) -m ruff check sim learner server tests
	$(PY) -m ruff format --check .
	$(PY) -m mypy

#: two workers (pytest-xdist, the test extra); tests/conftest.py says how tests are grouped
test: install lint
	$(PY) -m pytest -q -n 2 --dist loadgroup --durations=30
