# Set-up, demo and tests on a fresh Debian machine: `make demo`, `make test`.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
GL_PACKAGES := libegl1 libgl1-mesa-dri libosmesa6
DEMO_OUT ?= demo
# Test processes (pytest-xdist, each test file in one of them); 1: a single process, as plain pytest.
TEST_WORKERS ?= 2

.PHONY: setup system-deps demo test test-research test-rl bench bench-keras clean

# System GL libraries for MuJoCo's off-screen rendering: installed when missing and we are root.
system-deps:
	@missing=$$(for p in $(GL_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || echo $$p; done); \
	if [ -z "$$missing" ]; then exit 0; fi; \
	if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	  echo "installing $$missing"; \
	  apt-get -o DPkg::Lock::Timeout=600 update -qq && DEBIAN_FRONTEND=noninteractive apt-get -o DPkg::Lock::Timeout=600 install -y -qq --no-install-recommends $$missing; \
	else \
	  echo "note: missing GL packages: $$missing (run as root, or: sudo apt-get install $$missing)"; \
	fi

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install -q --upgrade pip "setuptools>=77"  # the SPDX `license` of pyproject.toml
	$(BIN)/python -m pip install -q -e '.[test,gym,ray]'
	# Test-only: DJITelloPy without its opencv-python (it would replace the headless OpenCV).
	$(BIN)/python -m pip install -q --no-deps djitellopy==2.5.0 av pillow
	touch $@

setup: system-deps $(VENV)/.installed

demo: setup
	$(BIN)/tello-mj gen-scene --seed 0 --out $(DEMO_OUT)/scene
	$(BIN)/tello-mj collect --samples 2000 --workers 2 --out $(DEMO_OUT)/data.h5
	rm -rf $(DEMO_OUT)/run  # (train refuses to start over a run it did not resume)
	$(BIN)/tello-mj train --data $(DEMO_OUT)/data.h5 --out $(DEMO_OUT)/run --epochs 3
	$(BIN)/tello-mj eval --flights 50 --workers 2 --out $(DEMO_OUT)/eval
	$(BIN)/tello-mj fly --flight 0 --out $(DEMO_OUT)/flight.mp4 > /dev/null
	@echo "demo: scene pictures in $(DEMO_OUT)/scene (top.png: map, view.png: drone camera);"
	@echo "      dataset $(DEMO_OUT)/data.h5 and its label histogram $(DEMO_OUT)/data.labels.png;"
	@echo "      a 3-epoch model in $(DEMO_OUT)/run (metrics.json, confusion.png, history.json);"
	@echo "      50 test flights of the shipped model: $(DEMO_OUT)/eval/report.md (+ PNGs);"
	@echo "      one of them as a video: $(DEMO_OUT)/flight.mp4 (command log $(DEMO_OUT)/flight.log)"

PYTEST = MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python -m pytest -q $(if $(filter 1,$(TEST_WORKERS)),,-n $(TEST_WORKERS) --dist loadfile)

test: setup
	$(PYTEST) tests

# The lab's tests: the studies, their measurement files and the docs sections they generate (research/).
test-research: setup
	$(PYTEST) research/tests

bench: setup
	LP_NUM_THREADS=0 MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python -m bench.bench_foundation --repeats 3
	LP_NUM_THREADS=0 MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python -m bench.bench_collect
	LP_NUM_THREADS=0 MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python -m bench.bench_compression
	LP_NUM_THREADS=0 MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python -m bench.bench_train
	LP_NUM_THREADS=0 MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python -m bench.bench_eval
	LP_NUM_THREADS=0 $(BIN)/python -m bench.bench_recurrent
	LP_NUM_THREADS=0 MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python -m bench.bench_compile_cache
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python -m bench.bench_serve
	LP_NUM_THREADS=0 MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python -m bench.bench_envs
	LP_NUM_THREADS=0 MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python -m bench.bench_appearance
	LP_NUM_THREADS=0 MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python -m bench.bench_cluster
	LP_NUM_THREADS=0 MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python -m bench.bench_eval --lockstep

# Stable-Baselines3 on the environment, in an environment of its own (PyTorch is large; TORCH names the
# wheel to install, e.g. a CPU-only build): its check_env without warnings, then PPO for 1,024 steps.
RL_VENV ?= .venv-rl
TORCH ?= torch
test-rl: setup
	test -x $(RL_VENV)/bin/python || $(PYTHON) -m venv $(RL_VENV)
	$(RL_VENV)/bin/python -m pip install -q "$(TORCH)" stable-baselines3 -e '.[gym]'
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(RL_VENV)/bin/python examples/train_ppo.py --steps 1024 --strict

# train_jax against Keras (installs tensorflow-cpu into bench/.keras-venv, not into the package's environment).
bench-keras: setup
	$(BIN)/python -m bench.bench_keras

clean:
	rm -rf $(VENV) $(DEMO_OUT) .pytest_cache
