# hypcli pipelines. Every target installs what it needs, so each works as the first command.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
HYP := $(VENV)/bin/hyp
STAMP := $(VENV)/.installed
DATA := datasets
SCALE ?= demo
JOBS ?= 2

.PHONY: install test demo minigrid montezuma-classifier montezuma-policy bench clean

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

# --- DoorMultiKey (MiniGrid) -------------------------------------------------------------
# Seed s runs on held-out task 3 + s mod 7. Options are pretrained in their task (train-options,
# chained starts) before the agent runs; flat baselines get no pretraining.
# demo: seeds 0 and 1 (tasks 3 and 4), small CNN classifiers, 8k pretraining steps per option
#       (the length of the epsilon schedule),
#       25k env steps per agent run, $(JOBS) runs at a time.
# paper: 10 seeds one after another, the paper's classifier preset (Nature CNN), 20k pretraining
#        steps per option and 200k env steps per agent run, one run at a time.
ifeq ($(SCALE),paper)
MG_SEEDS := 0 1 2 3 4 5 6 7 8 9
MG_STEPS := 200000
MG_OPT_STEPS := 20000
MG_PRESET := minigrid
MG_JOBS := 1
MG_CLS_MIN := 12
else
MG_SEEDS := 0 1
MG_STEPS := 25000
MG_OPT_STEPS := 8000
MG_PRESET := minigrid-demo
MG_JOBS := $(JOBS)
MG_CLS_MIN := 2
endif
MG_RUNS := runs/minigrid-$(SCALE)
# measured on a 2-core x86_64 machine: ~265 agent env steps/s per single-thread process;
# minutes per classifier run (3 methods per seed): ~2 with the small CNN, ~12 (estimated) Nature CNN
MG_RATE := 265

minigrid: $(STAMP)
	@n=$$(echo $(MG_SEEDS) | wc -w); steps=$$((n * 6 * $(MG_STEPS) + n * 40 * $(MG_OPT_STEPS))); \
	  echo "minigrid SCALE=$(SCALE): $$n seeds x (6 methods x $(MG_STEPS) agent steps + 40 options x" \
	       "$(MG_OPT_STEPS) pretraining steps) = $$steps env steps;" \
	       "estimated $$((steps / $(MG_RATE) / $(MG_JOBS) / 60 + n * 3 * $(MG_CLS_MIN) / $(MG_JOBS))) min on a 2-core machine"
	$(HYP) collect minigrid --seeds 0 --out $(DATA)/doormultikey-labeled.h5 --force --quiet
	$(HYP) collect minigrid --seeds 1,2 --unlabeled --out $(DATA)/doormultikey-unlabeled.h5 --force --quiet
	$(HYP) collect minigrid --seeds 3-9 --unlabeled --out $(DATA)/doormultikey-test.h5 --force --quiet
	$(HYP) inspect $(DATA)/doormultikey-labeled.h5 --montage figures/doormultikey-montage.png
	for s in $(MG_SEEDS); do for m in cnn standard divdis; do \
	  echo "$(HYP) train-classifiers --labeled $(DATA)/doormultikey-labeled.h5" \
	       "--unlabeled $(DATA)/doormultikey-unlabeled.h5 --subgoal all --method $$m --preset $(MG_PRESET)" \
	       "--seed $$s --threads 1 --out $(MG_RUNS)/classifiers/$$m-s$$s --force --quiet"; \
	done; done | xargs -P $(MG_JOBS) -I{} sh -c {}
	$(HYP) eval-classifiers $(MG_RUNS)/classifiers/divdis-s0 --data $(DATA)/doormultikey-test.h5
	$(HYP) saliency $(MG_RUNS)/classifiers/divdis-s0 --data $(DATA)/doormultikey-test.h5 --out figures/saliency
	for s in $(MG_SEEDS); do t=$$((3 + s % 7)); for m in standard divdis cnn perfect; do \
	  case $$m in perfect) c="";; *) c="--classifiers $(MG_RUNS)/classifiers/$$m-s$$s";; esac; \
	  echo "$(HYP) train-options $$c --task-seed $$t --steps $(MG_OPT_STEPS) --seed $$s --threads 1" \
	       "--out $(MG_RUNS)/options/$$m-t$$t-s$$s --force --quiet"; \
	done; done | xargs -P $(MG_JOBS) -I{} sh -c {}
	for s in $(MG_SEEDS); do t=$$((3 + s % 7)); for m in standard divdis cnn perfect flat-dqn flat-ppo; do \
	  case $$m in flat-*) c="";; perfect) c="--options $(MG_RUNS)/options/$$m-t$$t-s$$s";; \
	    *) c="--classifiers $(MG_RUNS)/classifiers/$$m-s$$s --options $(MG_RUNS)/options/$$m-t$$t-s$$s";; esac; \
	  echo "$(HYP) run-agent --method $$m $$c --task-seed $$t --steps $(MG_STEPS) --seed $$s --threads 1" \
	       "--out $(MG_RUNS)/agent/$$m-t$$t-s$$s --force --quiet"; \
	done; done | xargs -P $(MG_JOBS) -I{} sh -c {}
	$(HYP) plot $(MG_RUNS)/agent --out figures/minigrid-$(SCALE)

demo: minigrid

# --- Montezuma's Revenge -----------------------------------------------------------------
montezuma-classifier: $(STAMP)
	$(HYP) montezuma-classifier --scale $(SCALE) --seeds 0-2 --out runs/montezuma-classifier-$(SCALE)

montezuma-policy: montezuma-classifier
	$(HYP) montezuma-policy --scale $(SCALE) --classifiers runs/montezuma-classifier-$(SCALE) \
	  --out runs/montezuma-policy-$(SCALE)

# --- Benchmarks ----------------------------------------------------------------------------
bench: $(STAMP)
	for b in benchmarks/bench_*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

clean:
	rm -rf $(VENV) runs build *.egg-info
