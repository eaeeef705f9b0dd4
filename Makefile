# One test command and one demo, each creating .venv and installing the project first.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp

.PHONY: test demo bench clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev]'
	touch $(STAMP)

test: $(STAMP)
	$(PY) -m pytest -q

demo: $(STAMP)
	$(VENV)/bin/tentacle ik 0.12 0.10 0.08 0 0 1
	$(VENV)/bin/tentacle ik 0.0 0.0 0.5 1 0 0

clean:
	rm -rf $(VENV) .pytest_cache
