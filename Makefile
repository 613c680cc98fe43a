# Set-up, demo and tests on a fresh Debian machine: `make demo`, `make test`.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
GL_PACKAGES := libegl1 libgl1-mesa-dri libosmesa6
DEMO_OUT ?= demo
# Test processes (pytest-xdist, each test file in one of them); 1: a single process, as plain pytest.
TEST_WORKERS ?= 2

.PHONY: setup system-deps demo test bench clean

# System GL libraries for MuJoCo's off-screen rendering: installed when missing and we are root.
system-deps:
	@missing=$$(for p in $(GL_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || echo $$p; done); \
	if [ -z "$$missing" ]; then exit 0; fi; \
	if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	  echo "installing $$missing"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $$missing; \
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
	$(BIN)/tello-mj train --data $(DEMO_OUT)/data.h5 --out $(DEMO_OUT)/run --epochs 3
	$(BIN)/tello-mj eval --flights 50 --workers 2 --out $(DEMO_OUT)/eval
	$(BIN)/tello-mj fly --flight 0 --out $(DEMO_OUT)/flight.mp4 > /dev/null
	@echo "demo: scene pictures in $(DEMO_OUT)/scene (top.png: map, view.png: drone camera);"
	@echo "      dataset $(DEMO_OUT)/data.h5 and its label histogram $(DEMO_OUT)/data.labels.png;"
	@echo "      a 3-epoch model in $(DEMO_OUT)/run (metrics.json, confusion.png, history.json);"
	@echo "      50 test flights of the shipped model: $(DEMO_OUT)/eval/report.md (+ PNGs);"
	@echo "      one of them as a video: $(DEMO_OUT)/flight.mp4 (command log $(DEMO_OUT)/flight.log)"

test: setup
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python -m pytest -q $(if $(filter 1,$(TEST_WORKERS)),,-n $(TEST_WORKERS) --dist loadfile)

bench: setup
	LP_NUM_THREADS=0 MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python bench/bench_foundation.py --repeats 3
	LP_NUM_THREADS=0 MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python bench/bench_collect.py
	LP_NUM_THREADS=0 MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python bench/bench_compression.py
	LP_NUM_THREADS=0 MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python bench/bench_train.py
	LP_NUM_THREADS=0 MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python bench/bench_eval.py
	LP_NUM_THREADS=0 $(BIN)/python bench/bench_recurrent.py
	LP_NUM_THREADS=0 MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python bench/bench_compile_cache.py
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python bench/bench_serve.py
	LP_NUM_THREADS=0 MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python bench/bench_envs.py
	LP_NUM_THREADS=0 MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python bench/bench_appearance.py
	LP_NUM_THREADS=0 MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python bench/bench_cluster.py

clean:
	rm -rf $(VENV) $(DEMO_OUT) .pytest_cache
