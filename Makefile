# Ease-of-Reach Score: build the environment, run the demo, the tests and the benchmark.
PYTHON ?= python3
VENV   := .venv
STAMP  := $(VENV)/.installed

.PHONY: demo extras test test-all bench clean distclean

# The environment, from nothing: a venv with the package (editable) and its requirements; `make test`
# adds the extras (test; scan: scikit-learn, the scan tests' reference; cluster: Dask; view: `ers view`), which
# `make demo` does not need.
# Rebuilt only when pyproject.toml changes (the stamp files record the last install).
# eaik (the analytical IK) declares urchin, its URDF loader, and with it lxml, networkx, pyribbit,
# pyglet, PyOpenGL, freetype-py and six (~77 MB) that the package never imports: it builds EAIK's
# robot from pinocchio's screw axes and needs only numpy. pip cannot drop a dependency's dependency,
# so the package goes in without dependencies, then eaik alone with --no-deps, then every other
# requirement pyproject.toml pins; `pip check` still names the missing urchin.
STAMP_EXTRAS := $(VENV)/.installed-extras

.venv: $(STAMP)

# The requirements pyproject.toml pins: CORE=1 those without an extra, else the extras' alone.
REQUIRES = $(VENV)/bin/python -c 'import importlib.metadata as m, sys; core = sys.argv[1] == "1"; print(*(r.split(";")[0] for r in m.requires("ease_of_reach") if ("extra ==" not in r) == core), sep="\n")'

# The C kernels (src/ease_of_reach/arm/_kernels.c) are compiled by the editable install.
$(STAMP): pyproject.toml src/ease_of_reach/arm/_kernels.c
	test -x $(VENV)/bin/python || $(PYTHON) -m venv $(VENV)
	$(VENV)/bin/python -m pip install --no-deps -e .
	$(VENV)/bin/python -m pip install --no-deps $$($(REQUIRES) 1 | grep '^eaik')
	$(VENV)/bin/python -m pip install --no-warn-conflicts $$($(REQUIRES) 1 | grep -v '^eaik')
	touch $@

$(STAMP_EXTRAS): $(STAMP)
	$(VENV)/bin/python -m pip install --no-warn-conflicts $$($(REQUIRES) 0)
	touch $@

# The main job on the embedded default scene: where to park the wheelchair, checked exactly.
demo: .venv
	$(VENV)/bin/ers place default --out runs/demo --verify
	@echo "picture: runs/demo/placement.png"

# The suite without the slow end-to-end tests (`@pytest.mark.slow`: a fine map computed from nothing,
# a browser, a whole dataset-to-placement run, a scheduler's connect timeout); test-all runs them too.
# The optional extras alone (what `make test` adds), without running the tests.
extras: $(STAMP_EXTRAS)

test: $(STAMP_EXTRAS)
	$(VENV)/bin/python -m pytest -q -m "not slow"

test-all: $(STAMP_EXTRAS)
	$(VENV)/bin/python -m pytest -q

bench: $(STAMP_EXTRAS)
	$(VENV)/bin/python benchmarks/bench_estimate.py
	$(VENV)/bin/python benchmarks/bench_exact.py
	$(VENV)/bin/python benchmarks/bench_viewer.py
	$(VENV)/bin/python benchmarks/bench_ik.py

clean:
	rm -rf runs build .pytest_cache .hypothesis src/*.egg-info
	find . -path ./$(VENV) -prune -o -name __pycache__ -type d -prune -exec rm -rf {} +

# clean, and the environment too.
distclean: clean
	rm -rf $(VENV) src/ease_of_reach/arm/_kernels.*.so
