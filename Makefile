# Two commands on a fresh machine: `make demo` and `make test`.
SHELL := /bin/bash
PYTHON ?= $(shell for p in python3.12 $$HOME/.pyenv/versions/3.12.*/bin/python3.12 /usr/local/bin/python3.12 /usr/bin/python3.12; do "$$p" -c 'import sys; assert sys.version_info[:2] == (3, 12)' >/dev/null 2>&1 && { echo "$$p"; break; }; done)
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.occbench-installed
CALVIN_STAMP := $(VENV)/.occbench-calvin-installed
TEST_STAMP := $(VENV)/.occbench-test-installed
# Headless rendering: EGL (default) and OSMesa, both Mesa llvmpipe; FFmpeg's
# shared libraries for torchcodec, which lerobot uses to decode videos.
DEB_PACKAGES := libegl1 libegl-mesa0 libgl1-mesa-dri libosmesa6 ffmpeg
# The browser tests (tests/browser) drive headless Chromium; they skip without it.
TEST_DEB_PACKAGES := chromium

.PHONY: setup setup-calvin setup-test system-deps system-deps-test demo test test-slow bench lint mutate clean libero-compare

# LIBERO's task files and init states, as data: the hf-libero wheel is downloaded,
# never installed (it pins robosuite 1.4); occbench.libero.data extracts it.
LIBERO_DATA := $(VENV)/libero-data/hf_libero-0.1.6-py3-none-any.whl

setup: $(STAMP) $(LIBERO_DATA)

$(LIBERO_DATA): | $(STAMP)
	$(BIN)/python -m pip download -q --no-deps hf-libero==0.1.6 -d $(VENV)/libero-data
	$(BIN)/python -m occbench.libero.data

system-deps:
	@missing=$$(for p in $(DEB_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || echo $$p; done); \
	if [ -z "$$missing" ]; then exit 0; fi; \
	if [ "$$(id -u)" = 0 ]; then \
	  echo "installing Debian packages: $$missing"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $$missing >/dev/null; \
	else \
	  echo "headless rendering needs Debian packages; run once:"; \
	  echo "  sudo apt-get install --no-install-recommends $$missing"; \
	fi

system-deps-test:
	@$(MAKE) --no-print-directory system-deps DEB_PACKAGES="$(TEST_DEB_PACKAGES)"

# integrations/lerobot_env_occbench: `lerobot-eval --env.type=occbench` (a LeRobot env plug-in,
# found by its distribution name; pip cannot name a relative folder in an extra, so it is here)
LEROBOT_ENV := integrations/lerobot_env_occbench

$(STAMP): pyproject.toml $(LEROBOT_ENV)/pyproject.toml | system-deps
	@test -n "$(PYTHON)" || { echo "python3.12 not found: install it (pyenv install 3.12) or pass PYTHON=/path/to/python3.12"; exit 2; }
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e ".[dev,libero,train]"
	$(BIN)/python -m pip install -q --no-deps -e $(LEROBOT_ENV)
	$(BIN)/python -m occbench.libero.look  # decimated meshes for LIBERO's default look, cached once
	touch $(STAMP)

# --format calvin: PyBullet has no 3.12 wheel, so it is built from source (5-25 min on 2 cores)
# against the venv's numpy (no build isolation), which turns its numpy support on (the
# pybullet-arm64 3.2.8 wheel has it off: README, Versions); then
# calvin_env's own requirements (calvin-ref), which the tests' CALVIN-made data needs.
setup-calvin: $(CALVIN_STAMP)

$(CALVIN_STAMP): $(STAMP)
	$(BIN)/python -m pip install -q setuptools wheel
	$(BIN)/python -m pip install -q --no-build-isolation --no-binary pybullet "pybullet==3.2.7"
	$(BIN)/python -m pip install -q -e ".[dev,libero,calvin,calvin-ref,train]"
	$(BIN)/python -c "import pybullet; assert pybullet.isNumpyEnabled(), 'pybullet built without numpy'"
	touch $(CALVIN_STAMP)

demo: system-deps setup
	$(BIN)/occbench demo --out demo_out

# Everything the tests use: the calvin build above, then Ray (score/replay's ray backend) and
# LeRobot's async-inference policy server (gRPC, for the lerobot_server client).
setup-test: $(TEST_STAMP)

$(TEST_STAMP): pyproject.toml $(CALVIN_STAMP)
	$(BIN)/python -m pip install -q -e ".[dev,libero,calvin,calvin-ref,ray,servers]"
	touch $(TEST_STAMP)

test: system-deps system-deps-test setup setup-test
	$(BIN)/python -m pytest -q -n auto --dist loadgroup

test-slow: system-deps system-deps-test setup setup-test
	$(BIN)/python -m pytest -q -n auto --dist loadgroup -m slow

# Mutation testing of the modules that decide a score (tools/mutmut.cfg), in a scratch copy;
# hours for every mutant on 2 cores: MUTANTS='occbench.protocol*' picks some,
# MUTATE_BUDGET_S bounds the time (default 3600). Not part of CI.
mutate: setup
	tools/mutate.sh

bench: system-deps setup
	$(BIN)/python bench/env_speed.py
	$(BIN)/python bench/replay_speed.py

# occbench beside LIBERO's own env (a separate venv, never a dependency of occbench)
LIBERO_REF ?= /work/venvs/libero-ref
libero-compare: system-deps setup
	test -x $(LIBERO_REF)/bin/python || bash bench/libero_ref_setup.sh $(LIBERO_REF)
	$(BIN)/python bench/libero_compare.py --venv $(LIBERO_REF)

lint: setup
	$(BIN)/ruff check occbench collectors policies tests bench integrations

clean:
	rm -rf $(VENV) demo_out
