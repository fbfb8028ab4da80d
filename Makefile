# hypcli pipelines. Every target installs what it needs, so each works as the first command.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
HYP := $(VENV)/bin/hyp
STAMP := $(VENV)/.installed
SCALE ?= demo

.PHONY: install test demo minigrid figure5 montezuma-classifier montezuma-policy bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install --quiet --upgrade pip
	# torch first, pinned: a plain or open-ended torch would pull a multi-GB CUDA build
	$(VENV)/bin/pip install --quiet --no-compile torch==2.13.0
	$(VENV)/bin/pip install --quiet --no-compile -e ".[test,rl,bench]"
	# byte-compile on every core, where pip would on one; like pip, skip the files that do not
	# compile (torch ships tests in Python 3.12 syntax)
	$(PY) -m compileall -q -j 0 $(VENV)/lib > /dev/null || true
	touch $(STAMP)

install: $(STAMP)

# one pytest worker per core; worksteal rebalances when a few long learning tests land together
test: $(STAMP)
	$(VENV)/bin/pytest tests -n auto --dist worksteal

# --- Experiments: each target runs a packaged spec (hypcli/specs/) with `hyp sweep` --------
# A sweep runs every cell on a local Ray (one CPU each), skips the cells a previous run
# finished, and ends with the report (RUNS/report/report.md). `hyp sweep SPEC --dry-run`
# lists the cells and their estimated CPU-hours. SCALE: demo (default), small (DoorMultiKey
# only), study (Montezuma only: the diversity study's scale, 5 seeds) or paper.
minigrid: $(STAMP)
	$(HYP) sweep doormultikey-$(SCALE)

demo: $(STAMP)
	$(HYP) sweep doormultikey-demo

# Figure 5 on every test task 3-9, all six methods, 2 seeds (its dry run: README; resumable)
figure5: $(STAMP)
	$(HYP) sweep doormultikey-tasks

montezuma-classifier: $(STAMP)
	$(HYP) sweep montezuma-fig2-$(SCALE)

montezuma-policy: $(STAMP)
	$(HYP) sweep montezuma-fig34-$(SCALE)

# --- Benchmarks ----------------------------------------------------------------------------
bench: $(STAMP)
	for b in benchmarks/bench_*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

clean:
	rm -rf $(VENV) runs build *.egg-info
