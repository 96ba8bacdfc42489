# swarmtwin: `make demo` (sets up, then runs the main job on the shipped dataset) and `make test` (all tests).
SHELL := /bin/bash
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
BIN := target/release/swarmtwin
DEMO_OUT ?= out/demo
# libusb-1.0-0: open3d-cpu (stage 4) will not import without it.
APT_PACKAGES := mesa-vulkan-drivers libvulkan1 vulkan-tools fonts-dejavu-core libusb-1.0-0
# Mesa's drivers probe for a Wayland session and complain without a runtime directory: give them a private one.
export XDG_RUNTIME_DIR ?= /tmp/swarmtwin-runtime-$(shell id -u)

.PHONY: setup apt venv build demo test lint test-rust test-python clean runtime-dir

setup: apt venv build

# Mesa's lavapipe Vulkan driver (wgpu on the CPU when there is no GPU) and a font for plots; installed when missing.
apt:
	@missing=""; for p in $(APT_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  echo "installing:$$missing"; \
	  if [ "$$(id -u)" = 0 ]; then SUDO=""; else SUDO="sudo"; fi; \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq $$missing >/dev/null; \
	fi

venv: $(VENV)/.installed

# Both Python stages in one environment: recon/ (stage 1, pycolmap) and sim/site_mesh/ (stage 4, open3d, trimesh).
$(VENV)/.installed: recon/pyproject.toml sim/site_mesh/pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e "recon[test]" -e "sim/site_mesh[test]"
	touch $@

build:
	cargo build --release --locked

demo: setup runtime-dir
	$(BIN) run datasets/brighton_beach/images -o $(DEMO_OUT)

lint:
	cargo fmt --all --check
	cargo clippy --workspace --all-targets --locked -- -D warnings

runtime-dir:
	@mkdir -p -m 0700 $(XDG_RUNTIME_DIR)

test-rust: runtime-dir
	SWARMTWIN_PYTHON=$(abspath $(PY)) cargo test --workspace --locked

test-python:
	cd recon && ../$(PY) -m pytest -q
	cd sim/site_mesh && ../../$(PY) -m pytest -q

test: setup lint test-rust test-python

clean:
	rm -rf target $(VENV) out
