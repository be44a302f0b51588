# Two entry points do all set-up on a fresh Debian machine: `make demo` and `make test`.
SHELL := /bin/bash
PY    ?= python3
VENV  := .venv
BIN   := $(VENV)/bin
STAMP := $(VENV)/.installed
# Debian packages: python3-venv (venv), libgl1/libegl1/libx11-6/libusb-1.0-0/libgomp1 (open3d's
# shared libraries), wordnet-base (WordNet data for the Grounding Agent, read through nltk), iproute2 (ip netns,
# tc: the multi-host tests, tests/test_deploy_netns.py).
SYSDEPS := python3-venv libgl1 libegl1 libx11-6 libusb-1.0-0 libgomp1 wordnet-base chromium fonts-dejavu-core espeak-ng iproute2
DEFAULT_LOG := logs/default.mcap

.PHONY: demo test bench sysdeps venv bytecode clean

sysdeps:
	@missing=""; for p in $(SYSDEPS); do \
	  dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q "install ok installed" || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  echo "installing system packages:$$missing"; \
	  SUDO=""; if [ "$$(id -u)" != 0 ]; then \
	    command -v sudo >/dev/null || { echo "error: need root or sudo to apt-get install$$missing" >&2; exit 1; }; SUDO=sudo; fi; \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq $$missing; \
	fi

$(STAMP): pyproject.toml | sysdeps
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[test]'
	@# the WordNet cache, built once per machine here instead of in the user's first command (12 s)
	$(BIN)/python -c "from mapg_robot.grounding import wordnet; st = wordnet.warm(); print('WordNet cache:', st.error or f'ready ({st.load_s:.1f} s)')"
	touch $(STAMP)

# Bytecode, kept current on every make (compileall skips what is up to date): with PYTHONDONTWRITEBYTECODE set
# (as on CI) Python never writes it, and every command compiled ~110 of our modules again (+0.2-0.35 s of a
# cold `mapg ground`); compiled once at install only, it went stale with the first edit or pull.
bytecode: $(STAMP)
	@$(BIN)/python -m compileall -q mapg_robot drivers

venv: sysdeps $(STAMP) bytecode

demo: venv
	$(BIN)/mapg demo $(DEFAULT_LOG)

test: venv
	$(BIN)/python -m pytest -q -m "not slow"

bench: venv
	$(BIN)/mapg bench bus --report out/bench_bus.json
	$(BIN)/mapg bench replay $(DEFAULT_LOG) --report out/bench_replay.json
	$(BIN)/mapg map $(DEFAULT_LOG) --out out/maps/default
	$(BIN)/mapg bench mapping --quick --json out/bench_mapping.json
	$(BIN)/mapg bench grounding --seeds 10 --queries 360 --out out/bench_grounding
	$(BIN)/mapg bench motion --queries 20 --report out/bench_motion.json

clean:
	rm -rf $(VENV) cache out
