# Two entry points, each doing its own set-up in .venv:
#   make demo   -- the main job
#   make test   -- the test suite (what CI runs)
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q torch==2.13.0
	$(BIN)/pip install -q -e '.[torch,mbrl,envs,test,dev,bench]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/stlc check specs/*.stl
	$(BIN)/stlc eval specs/cartpole.stl --trace specs/traces/cartpole_demo.csv
	$(BIN)/python -m mbrl.demo

test: $(STAMP)
	$(BIN)/ruff check stlc mbrl tests benchmarks
	$(BIN)/mypy
	$(BIN)/python -m pytest -n 2 -q

clean:
	rm -rf $(VENV) build *.egg-info
