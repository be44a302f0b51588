# Two entry points do all set-up on a fresh Debian machine: `make demo` and `make test`.
SHELL := /bin/bash
PY    ?= python3
VENV  := .venv
BIN   := $(VENV)/bin
STAMP := $(VENV)/.installed
SYSDEPS := libusb-1.0-0 libgomp1
DEFAULT_LOG := logs/default.mcap

.PHONY: demo test bench sysdeps venv clean

sysdeps:
	@missing=""; for p in $(SYSDEPS); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  echo "installing system packages:$$missing"; \
	  SUDO=""; [ "$$(id -u)" = 0 ] || SUDO=sudo; \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq $$missing; \
	fi

$(STAMP): pyproject.toml | sysdeps
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[test]'
	touch $(STAMP)

venv: sysdeps $(STAMP)

demo: venv
	$(BIN)/mapg demo $(DEFAULT_LOG)

test: venv
	$(BIN)/python -m pytest -q -m "not slow"

bench: venv
	$(BIN)/mapg bench bus
	$(BIN)/mapg bench replay $(DEFAULT_LOG)

clean:
	rm -rf $(VENV) cache out
