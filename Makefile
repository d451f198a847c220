# Two entry points (README): `make demo` runs the main job on the simulated default; `make test` runs the tests.
# Both create the virtual environment and install the project from its own files.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl
export HF_HUB_OFFLINE ?= 1

.PHONY: demo test lint bench bench-anchors clean

$(STAMP): pyproject.toml cdpr_gym/plugins/lerobot_robot_cdpr/pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]' -e cdpr_gym/plugins/lerobot_robot_cdpr  # + the lerobot plugins
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/cdpr demo --out out/demo

test: $(STAMP)
	$(BIN)/python -m pytest -q

lint: $(STAMP)
	$(BIN)/ruff check .

bench: $(STAMP)
	$(BIN)/cdpr bench core --json out/bench_core.json
	$(BIN)/cdpr bench env --json out/bench_env.json

# gym-aloha (the env benchmark's anchor) pins mujoco<3.9: it lives in its own interpreter
bench-anchors: $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[bench]'
	test -x out/venv-aloha/bin/python || $(PY) -m venv out/venv-aloha
	out/venv-aloha/bin/python -m pip install --quiet gym-aloha

clean:
	rm -rf $(VENV) out
