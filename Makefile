# Two entry points, each doing its own set-up in .venv:
#   make demo   -- the main job
#   make test   -- the test suite (what CI runs), then the install check (tests/install/)
#   make docs   -- the documentation site into site/ (mkdocs.yml), strict: a broken link fails
#   make test-fast -- what a contributor runs while working: every test but the slow tier
#                     (tests/slow_tier.py), under 3 minutes on two cores
#
# Every install takes the exact versions of constraints.txt. torch is pinned there to 2.13.0,
# and pip takes whatever 2.13.0 build its index offers: the CPU build where one lies in pip's
# find-links (as on the machines this project is developed on), PyPI's default elsewhere (the
# CUDA build on Linux). For the CPU build anywhere: make test TORCH_INDEX=https://download.pytorch.org/whl/cpu
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
PIP := $(BIN)/pip install -q -c constraints.txt
TORCH_INDEX ?=

.PHONY: demo test test-fast docs install-check lint constraints clean

$(STAMP): pyproject.toml constraints.txt
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(if $(TORCH_INDEX),$(PIP) torch --index-url $(TORCH_INDEX))
	$(PIP) -e '.[mbrl,envs,test,dev,bench,examples,docs]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/stlc check specs/*.stl
	$(BIN)/stlc eval specs/cartpole.stl --trace specs/traces/cartpole_demo.csv
	$(BIN)/python -m mbrl.demo

test: $(STAMP)
	$(BIN)/ruff check stlc mbrl tests benchmarks examples
	$(BIN)/mypy
	$(BIN)/python -m pytest -n 2 -q
	$(MAKE) --no-print-directory install-check
	$(MAKE) --no-print-directory docs

test-fast: $(STAMP)
	$(BIN)/python -m pytest -n 2 -q -m "not slow"

# The site (mkdocs.yml; docs/site_hooks.py generates the index, the API and CLI references and
# the gallery): --strict fails on a broken link or anchor, a page missing from the nav, a bad
# cross-reference. Never --quiet: mkdocs 1.6 then stops counting warnings and --strict passes
# anything (tests/test_docs_site.py). NO_MKDOCS_2_WARNING: mkdocs-material's banner.
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --site-dir site

# What a stranger gets from `pip install`: the wheel in a clean virtualenv, used from a folder
# outside the checkout (tests/install/check_wheel.py says what it checks).
install-check: $(STAMP)
	$(BIN)/python tests/install/check_wheel.py

constraints: $(STAMP)
	{ sed -n '1,3p' constraints.txt; $(BIN)/pip freeze --exclude-editable | grep -v '^stlc' \
	  | sed 's/^torch==\([0-9.]*\)+cpu$$/torch==\1/'; } > constraints.txt.new
	mv constraints.txt.new constraints.txt

clean:
	rm -rf $(VENV) build site *.egg-info
