# hypcli pipelines. Every target installs what it needs, so each works as the first command.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
HYP := $(VENV)/bin/hyp
STAMP := $(VENV)/.installed
DATA := datasets

.PHONY: install test demo bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install --quiet --upgrade pip
	# torch first, pinned: a plain or open-ended torch would pull a multi-GB CUDA build
	$(VENV)/bin/pip install --quiet torch==2.13.0
	$(VENV)/bin/pip install --quiet -e ".[test,rl,bench]"
	touch $(STAMP)

install: $(STAMP)

test: $(STAMP)
	$(VENV)/bin/pytest tests

# The DoorMultiKey demo pipeline.
demo: $(STAMP)
	$(HYP) collect minigrid --seeds 0 --out $(DATA)/doormultikey-labeled.h5 --force
	$(HYP) collect minigrid --seeds 1,2 --unlabeled --out $(DATA)/doormultikey-unlabeled.h5 --force
	$(HYP) collect minigrid --seeds 3-9 --unlabeled --out $(DATA)/doormultikey-test.h5 --force
	$(HYP) inspect $(DATA)/doormultikey-labeled.h5 --montage figures/doormultikey-montage.png

bench: $(STAMP)
	$(PY) benchmarks/bench_collect.py

clean:
	rm -rf $(VENV) runs build src/*.egg-info
