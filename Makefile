# One test command and one demo, each creating .venv and installing the project first.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
DEMO := out/demo

.PHONY: test demo sysdeps clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev]'
	touch $(STAMP)

# The demo uses the viewer extra (its last line suggests `tentacle view`), not the test tools.
DEMO_STAMP := $(VENV)/.demo-stamp
$(DEMO_STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[viewer]'
	touch $(DEMO_STAMP)

# Planner Arena, the viewer of tentacle bench's databases, in a venv of its own (it pins its
# own dependencies; about 1 GB and 2 minutes, once): the suite loads a fresh database with it.
ARENA := .venv-arena
ARENA_STAMP := $(ARENA)/.installed-stamp
PLANNERARENA := plannerarena==1.0.1
$(ARENA_STAMP):
	test -x $(ARENA)/bin/python || $(PYTHON) -m venv $(ARENA)
	$(ARENA)/bin/python -m pip install -q --upgrade pip
	$(ARENA)/bin/python -m pip install -q '$(PLANNERARENA)'
	touch $(ARENA_STAMP)

# Debian packages the tests use: Chromium for the viewer's browser test.
sysdeps:
	@command -v chromium >/dev/null 2>&1 || { \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; \
	  else \
	    echo "note: chromium is missing and cannot be installed here; the viewer's browser test will fail"; \
	  fi; }

# Four workers on the machine's two cores: many tests wait on the fresh processes they
# start, so two workers left a third of the CPU idle (305 s against 248-267 s with four). A
# module's tests stay on one worker, so its module fixtures are built once.
test: $(STAMP) $(ARENA_STAMP) sysdeps
	TENTACLE_ARENA_PYTHON=$(CURDIR)/$(ARENA)/bin/python $(PY) -m pytest -q -n 4 --dist loadscope

# Compile the kernels first (about a minute, once; then a second), solve one pose, generate
# a scene, plan every target, draw one plan and execute it on the simulated servo bus
# (through the real Dynamixel SDK).
demo: $(DEMO_STAMP)
	mkdir -p $(DEMO)
	$(VENV)/bin/tentacle warmup
	$(VENV)/bin/tentacle ik 0.12 0.10 0.08 0 0 1
	$(VENV)/bin/tentacle scene generate clutter --seed 1 -o $(DEMO)/clutter.yaml
	$(VENV)/bin/tentacle plan $(DEMO)/clutter.yaml --all --seed 1 --out $(DEMO)/plan.json
	$(VENV)/bin/tentacle render $(DEMO)/plan-t0.json -o $(DEMO)/plan-t0.png
	$(VENV)/bin/tentacle execute $(DEMO)/plan-t0.json --port sim --mode blended
	@echo "demo outputs in $(DEMO)/ (scene, plans, picture); try: $(VENV)/bin/tentacle view $(DEMO)/plan-t0.json"

clean:
	rm -rf $(VENV) $(ARENA) .pytest_cache out
