# Ease-of-Reach Score: build the environment, run the demo, the tests and the benchmark.
PYTHON ?= python3
VENV   := .venv
STAMP  := $(VENV)/.installed

.PHONY: demo test bench clean distclean

# The environment, from nothing: a venv with the package (editable) and the test extras.
# Rebuilt only when pyproject.toml changes (the stamp file records the last install).
.venv: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(VENV)/bin/python || $(PYTHON) -m venv $(VENV)
	$(VENV)/bin/python -m pip install -e ".[test]"
	touch $@

# The main job on the embedded default scene: where to park the wheelchair, checked exactly.
demo: .venv
	$(VENV)/bin/ers place default --out runs/demo --verify
	@echo "picture: runs/demo/placement.png"

test: .venv
	$(VENV)/bin/python -m pytest -q

bench: .venv
	$(VENV)/bin/python benchmarks/bench_estimate.py
	$(VENV)/bin/python benchmarks/bench_exact.py

clean:
	rm -rf runs build .pytest_cache .hypothesis src/*.egg-info
	find . -path ./$(VENV) -prune -o -name __pycache__ -type d -prune -exec rm -rf {} +

# clean, and the environment too.
distclean: clean
	rm -rf $(VENV)
