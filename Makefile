# The two commands of a fresh machine (README): `make quickstart` and `make test`.
# Both create .venv at the repo root on first use, then reuse it.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
# torch 2.14.1 + torchvision 0.29.1 is the pair that imports together on the reference machine.
TORCH_PINS ?= torch==2.14.1 torchvision==0.29.1

$(VENV)/.installed: pyproject.toml edge_runtime/pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q $(TORCH_PINS)
	$(PY) -m pip install -q -e '.[dev]' -e './edge_runtime[dds]'
	touch $@

install: $(VENV)/.installed

quickstart: $(VENV)/.installed
	$(VENV)/bin/gmn quickstart

test: $(VENV)/.installed
	$(PY) -m pytest -q

test-slow: $(VENV)/.installed
	$(PY) -m pytest -q -m slow

.PHONY: install quickstart test test-slow
