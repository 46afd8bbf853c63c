# torcs-lerobot set-up and everyday commands. `make demo` and `make test` do the whole set-up.
SHELL := /bin/bash
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.torcs-lerobot-installed
# Debian packages we use: ffmpeg (torchcodec's shared libraries), torcs-data (TORCS's 38 tracks).
APT_PACKAGES ?= ffmpeg torcs-data
APT_STAMP := $(VENV)/.apt-installed

.PHONY: setup system-packages demo test bench clean-venv

# Area fragments (hub mirror venv, real TORCS build) add their set-up targets to EXTRA_SETUP.
EXTRA_SETUP :=
-include mk/*.mk

# Python 3.12: python3.12 on PATH if it runs, else pyenv's newest 3.12.
PYTHON312 := $(shell for p in "$$(command -v python3.12 2>/dev/null)" $$(ls -d $${PYENV_ROOT:-$$HOME/.pyenv}/versions/3.12*/bin/python3.12 2>/dev/null | sort -V -r); do \
  [ -n "$$p" ] && "$$p" -c 'import sys; assert sys.version_info[:2] == (3, 12)' 2>/dev/null && { echo "$$p"; break; }; done)

$(VENV)/bin/python:
	@if [ -z "$(PYTHON312)" ]; then echo "error: Python 3.12 not found; install it (e.g. 'pyenv install 3.12') and rerun" >&2; exit 1; fi
	@echo ">> creating $(VENV) with $(PYTHON312)"
	$(PYTHON312) -m venv $(VENV)

system-packages: $(APT_STAMP)
$(APT_STAMP): | $(VENV)/bin/python
	@if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	  missing=$$(for p in $(APT_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || echo $$p; done); \
	  if [ -n "$$missing" ]; then echo ">> apt-get install $$missing"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $$missing >/dev/null; \
	  else echo ">> system packages present: $(APT_PACKAGES)"; fi; \
	else echo ">> not root: skipping apt packages ($(APT_PACKAGES)); install them yourself for video decoding with torchcodec and TORCS tracks"; fi
	@touch $@

$(STAMP): pyproject.toml | $(VENV)/bin/python
	@echo ">> installing torcs-lerobot and its test dependencies into $(VENV)"
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test]'
	@touch $@

setup: $(STAMP) $(APT_STAMP) $(EXTRA_SETUP)

demo: setup
	$(PY) -m torcs_lerobot.demo --output outputs/demo

# Two pytest-xdist workers, each test module on one worker (its module fixtures made once): run alone,
# the suite keeps about one core busy; on the 2-core CI machine two workers took it from 24.8 to 12.5 min.
PYTEST_WORKERS ?= 2
test: setup
	$(PY) -m pytest -q -n $(PYTEST_WORKERS) --dist loadfile tests

bench: setup
	$(PY) -m benchmarks.run

clean-venv:
	rm -rf $(VENV)
