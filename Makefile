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

AIRSIM_VENV := .venv-airsim
SB3_VENV := .venv-sb3
PEER_OUT ?= out/sb3_peer
COSYS_VENV := .venv-cosys

.PHONY: docs reference policy detector sb3-peer setup apt venv build package wheel demo validate test lint test-rust test-python test-package test-airsim test-tutorials clients clean runtime-dir

setup: apt venv build package

# Mesa's lavapipe Vulkan driver (wgpu on the CPU when there is no GPU) and a font for plots; installed when missing.
apt:
	@missing=""; for p in $(APT_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  echo "installing:$$missing"; \
	  if [ "$$(id -u)" = 0 ]; then SUDO=""; else SUDO="sudo"; fi; \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq $$missing >/dev/null; \
	fi

venv: $(VENV)/.installed

# Both Python stages in one environment: recon/ (stage 1, pycolmap) and sim/site_mesh/ (stage 4, open3d, trimesh),
# and maturin for the package (`make package`).
$(VENV)/.installed: recon/pyproject.toml sim/site_mesh/pyproject.toml python/pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e "recon[test]" -e "sim/site_mesh[test]" maturin==1.16.0
	touch $@

# The CLI and the package's extension in one invocation, so both are built with one set of dependency features:
# `maturin` (make package) and `cargo test --workspace` then reuse every compiled dependency (built apart, the
# extension's numpy/pyo3 would turn on default features of num-complex and friends and recompile nalgebra, candle).
build:
	cargo build --release --locked -p swarmtwin -p swarmtwin-python

# The Python package `swarmtwin` (python: the pyo3 extension, abi3 for CPython >= 3.11, and its Gymnasium /
# PettingZoo wrappers), built in release and installed editable into .venv with its pinned dependencies. Cargo
# rebuilds only what changed; the extension shares `make build`'s compiled dependencies. TrackEval, the tracking
# metrics' reference in the package's tests, without its dependencies (see python/pyproject.toml).
package: venv
	cd python && VIRTUAL_ENV=$(abspath $(VENV)) ../$(VENV)/bin/maturin develop --release --locked --extras test,sweep -q
	$(PY) -m pip install -q --no-deps trackeval==1.3.0 rotorpy==3.0.0

# A wheel for another environment: `pip install target/wheels/swarmtwin-*.whl`.
wheel: venv
	cd python && ../$(VENV)/bin/maturin build --release --locked

# The stock AirSim Python clients the server is tested with, each in its own venv (both need numpy < 2).
# airsim 1.8.1 ships only an sdist whose setup.py imports numpy and msgpackrpc: install those first, then build it
# without isolation (shared/design/airsim-rpc.md §10).
clients: $(AIRSIM_VENV)/.installed $(COSYS_VENV)/.installed

$(AIRSIM_VENV)/.installed:
	test -x $(AIRSIM_VENV)/bin/python || $(PYTHON) -m venv $(AIRSIM_VENV)
	$(AIRSIM_VENV)/bin/pip install -q --upgrade pip
	$(AIRSIM_VENV)/bin/pip install -q setuptools wheel "numpy<2" msgpack-rpc-python==0.4.1 pytest==8.4.2
	$(AIRSIM_VENV)/bin/pip install -q --no-build-isolation airsim==1.8.1
	touch $@

$(COSYS_VENV)/.installed:
	test -x $(COSYS_VENV)/bin/python || $(PYTHON) -m venv $(COSYS_VENV)
	$(COSYS_VENV)/bin/pip install -q --upgrade pip
	$(COSYS_VENV)/bin/pip install -q cosysairsim==3.5.0 "numpy<2" pytest==8.4.2
	touch $@

# A small confrontation policy for fission_fusion (`train-policy` at its defaults but 400 000 steps: about 50 s
# here), trained once into $(POLICY): the demo's validation flies it beside the heuristic.
POLICY ?= out/policy
$(POLICY)/policy.json: | build
	$(BIN) train-policy fission_fusion -o $(POLICY) --steps 400000
policy: $(POLICY)/policy.json

# The learned detector (`train-detector`) for the demo site: a dataset of its frames with aircraft placed in view
# (clear, fog and dusk in turn), trained on, then scored on frames of other seeds it never saw ->
# $(DETECTOR)/model.onnx and $(DETECTOR)/eval-held_out/det_eval.json. Needs the demo site (`make demo` builds it).
# The datasets are rendered once; an interrupted training resumes. To train again with other DETECTOR_STEPS, remove
# $(DETECTOR) first (extending a finished run restarts its learning-rate schedule, which scored worse: benchmarks.md).
DETECTOR ?= out/detector
DETECTOR_DATA ?= out/detector_data
DETECTOR_STEPS ?= 1000
# `make demo` flies $(DETECTOR)'s model when there is one, else trains a quick one of DEMO_DETECTOR_STEPS (about 3
# minutes here) into DEMO_DETECTOR, to stay within its time.
DEMO_DETECTOR ?= $(DEMO_OUT)/detector
DEMO_DETECTOR_STEPS ?= 400
LEARNED_MODEL = $(if $(wildcard $(DETECTOR)/model.onnx),$(DETECTOR)/model.onnx,$(DEMO_DETECTOR)/model.onnx)
detector: runtime-dir | build
	$(BIN) dataset $(DEMO_OUT)/site -o $(DETECTOR_DATA)/train --frames 2000 --seed 100 --conditions clear,fog,dusk
	$(BIN) dataset $(DEMO_OUT)/site -o $(DETECTOR_DATA)/held_out --frames 300 --seed 1 --conditions clear,fog,dusk
	$(BIN) train-detector $(DETECTOR_DATA)/train -o $(DETECTOR) --steps $(DETECTOR_STEPS) \
	  $$(test -f $(DETECTOR)/state.json && echo --resume)
	$(BIN) eval-detector $(DETECTOR) $(DETECTOR_DATA)/held_out

# The whole job, then the main one: `run` (site, splats, mesh, fly-through, a swarm run), then the learned detector
# for that site (`make detector`'s, or a quick one of DEMO_DETECTOR_STEPS when there is none), then `validate` on the same site
# (ground-truth vs camera perception, clear and fog, with the three detectors, the realistic channel, and the
# ground-truth run again with the trained policy) -> $(DEMO_OUT)/report.html. validate exits 1 when an acceptance
# check fails: the demo shows that verdict (report.html opens with it) and still succeeds; bad input (exit 2) fails it.
demo: setup runtime-dir policy
	@start=$$(date +%s); \
	$(BIN) run datasets/brighton_beach/images -o $(DEMO_OUT) && \
	site=$$(date +%s) && \
	{ test -f $(LEARNED_MODEL) || \
	  $(MAKE) --no-print-directory detector DETECTOR=$(DEMO_DETECTOR) DETECTOR_STEPS=$(DEMO_DETECTOR_STEPS); } && \
	det=$$(date +%s) && \
	{ $(BIN) validate datasets/brighton_beach/images -o $(DEMO_OUT) --conditions clear,fog $(VALIDATE_CAMERA) \
	  --detectors $(VALIDATE_DETECTORS) --policy $(POLICY) --negative-control --junit $(DEMO_OUT)/junit.xml \
	  || test $$? -eq 1; } && \
	end=$$(date +%s) && \
	echo "make demo: $$(( end - start )) s after the build and the policy: the site $$(( site - start )) s, the detector $$(( det - site )) s, the validation $$(( end - det )) s"

# The main job with sensor-in-the-loop: the demo's site (reused when `make demo` built it), then the swarm with
# ground-truth perception, camera perception (clear and fog) and the realistic channel -> $(DEMO_OUT)/report.html.
# The cameras at the scenario's own size and rate (256x144, 2 Hz: with the paper's 1 s swarm step one tick per
# step), rendered by the native CPU renderer where there is no GPU (`--renderer auto`). Smaller or sparser, e.g.
# VALIDATE_CAMERA="--camera-size 128x72 --perception-hz 0.25" VALIDATE_DETECTORS=change,egomotion, for a quick
# look (the learned detector runs at the size it was trained for only).
VALIDATE_CAMERA ?=
VALIDATE_DETECTORS ?= change,egomotion,onnx:$(LEARNED_MODEL)
validate: setup runtime-dir policy
	test -f $(LEARNED_MODEL) || $(MAKE) --no-print-directory detector DETECTOR=$(DEMO_DETECTOR) DETECTOR_STEPS=$(DEMO_DETECTOR_STEPS)
	$(BIN) validate datasets/brighton_beach/images -o $(DEMO_OUT) --conditions clear,fog $(VALIDATE_CAMERA) \
	  --detectors $(VALIDATE_DETECTORS) --policy $(POLICY) --negative-control --junit $(DEMO_OUT)/junit.xml || test $$? -eq 1

# The peer learner (not part of `make test`: CPU torch is large): Stable-Baselines3 PPO with its defaults on
# swarmtwin/Confrontation-v0 through the package's wheel, beside `train-policy` at its defaults and at the return
# objective alone (no risk budget), each trained once per seed in $(PEER_SEEDS), all evaluated on the same 100
# held-out episodes -> $(PEER_OUT)/sb3_peer.json. SB3's runs are kept per seed, so an interrupted run resumes; for
# a fresh comparison in one hour, `rm -rf $(PEER_OUT)` first.
PEER_SEEDS ?= 1 2 3
$(SB3_VENV)/.installed:
	test -x $(SB3_VENV)/bin/python || $(PYTHON) -m venv $(SB3_VENV)
	$(SB3_VENV)/bin/pip install -q --upgrade pip
	$(SB3_VENV)/bin/pip install -q torch==2.15.0 stable-baselines3==2.9.2
	touch $@

comma := ,
sb3-peer: build wheel $(SB3_VENV)/.installed runtime-dir
	$(SB3_VENV)/bin/pip install -q --force-reinstall target/wheels/swarmtwin-0.1.0-cp311-abi3-*.whl
	rm -rf $(PEER_OUT)/ours_*   # the learners train in the same hour: ours again too
	for s in $(PEER_SEEDS); do \
	  $(BIN) train-policy fission_fusion --seed $$s -o $(PEER_OUT)/ours_defaults_$$s && \
	  $(BIN) train-policy fission_fusion --seed $$s --config sim/policy/configs/return_only.toml -o $(PEER_OUT)/ours_return_$$s || exit 1; \
	done
	$(SB3_VENV)/bin/python python/benchmarks/sb3_peer.py -o $(PEER_OUT) --seeds $(subst $() ,$(comma),$(strip $(PEER_SEEDS))) \
	  --ours "defaults=$(subst $() ,$(comma),$(foreach s,$(PEER_SEEDS),$(PEER_OUT)/ours_defaults_$(s)))" \
	  --ours "return only=$(subst $() ,$(comma),$(foreach s,$(PEER_SEEDS),$(PEER_OUT)/ours_return_$(s)))"

lint:
	cargo fmt --all --check
	cargo clippy --workspace --all-targets --locked -- -D warnings

runtime-dir:
	@mkdir -p -m 0700 $(XDG_RUNTIME_DIR)

# In the release profile: it shares every dependency with `make build` (no second compile of wgpu, candle, parry)
# and the GPU, training and simulation tests run optimised.
test-rust: runtime-dir
	SWARMTWIN_PYTHON=$(abspath $(PY)) cargo test --workspace --release --locked

test-python:
	cd recon && ../$(PY) -m pytest -q
	cd sim/site_mesh && ../../$(PY) -m pytest -q

# The Python package against the CLI it wraps.
test-package: build package runtime-dir
	cd python && SWARMTWIN_BIN=$(abspath $(BIN)) ../$(PY) -m pytest -q

# `swarmtwin serve` driven by both stock clients.
test-airsim: build clients runtime-dir
	SWARMTWIN_BIN=$(abspath $(BIN)) $(AIRSIM_VENV)/bin/python -m pytest -q sim/airsim/tests/python
	SWARMTWIN_BIN=$(abspath $(BIN)) $(COSYS_VENV)/bin/python -m pytest -q sim/airsim/tests/python

# Every command of the tutorials (docs/src/tutorials), run as a reader runs them, on a synthetic survey.
test-tutorials: build package clients runtime-dir
	SWARMTWIN_BIN=$(abspath $(BIN)) SWARMTWIN_PYTHON=$(abspath $(PY)) $(PY) -m pytest -q -rs tests/test_tutorials.py

test: setup lint test-rust test-python test-package test-airsim test-tutorials docs

# The user's guide (docs/, an mdBook) -> target/book/index.html. mdbook is installed from crates.io into .tools/ on
# first use. The book's links and its generated reference pages are checked first (tests/docs.rs,
# tests/reference.rs; `--workspace`, so the tests reuse `make test-rust`'s compiled dependencies: built for the
# root package alone, cargo would resolve other features and compile most of the tree again); a warning from mdbook
# fails the build.
MDBOOK_VERSION := 0.4.52
MDBOOK := .tools/bin/mdbook
$(MDBOOK):
	cargo install mdbook --version $(MDBOOK_VERSION) --locked --no-default-features --features search --root .tools -q

docs: $(MDBOOK)
	cargo test --workspace --release --locked --test docs --test reference -q
	@$(MDBOOK) build docs 2>&1 | tee target/mdbook.log; ! grep -E "WARN|ERROR" target/mdbook.log
	@echo "the book: target/book/index.html"

# Rewrite the generated reference pages (command line, configuration) after a change to the CLI or a config struct.
reference:
	SWARMTWIN_UPDATE_REFERENCE=1 cargo test --workspace --release --locked --test reference -q

clean:
	rm -rf target $(VENV) $(AIRSIM_VENV) $(COSYS_VENV) $(SB3_VENV) .tools out
