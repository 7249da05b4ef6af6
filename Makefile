# `make test` and `make run` work on a fresh clone: they create .venv and install into it.
VENV ?= .venv
PY := $(VENV)/bin/python
PIP := $(PY) -m pip --disable-pip-version-check -q
# The CPU build of torch available on this machine; an unpinned torch resolves to a multi-GB CUDA build.
TORCH ?= torch==2.13.0

.PHONY: run test test-slow lint clean models model-seeds recipe-seeds

# quiet on stdout (the steps said on stderr): `make run ARGS=--json` prints the summary alone there, first run too
$(VENV)/.installed: pyproject.toml
	@echo "installing into $(VENV) (about 5 minutes; pip is quiet meanwhile)" >&2
	@test -x $(PY) || python3 -m venv $(VENV) >&2
	@echo "installing $(TORCH) (the CPU build)" >&2
	@$(PIP) install $(TORCH) >&2
	@echo "installing the project and its dependencies" >&2
	@$(PIP) install -e '.[dev]' >&2
	@touch $@

run: $(VENV)/.installed
	@$(VENV)/bin/lila-run $(ARGS)

# OpenBLAS picks its kernels by CPU, and its AVX-512 ones round differently from its AVX2 ones: the bundled models
# (and the fingerprints that check them, tests/test_bundled_models.py) were made with the AVX2 (Haswell) kernels,
# which every x86-64 machine here has, so tests and `make models` use those everywhere. torch's oneDNN does the
# same for the decoders' layers: on a machine with AVX-512 the bundled models decoded other last digits
# (tests/test_models.py's hashes, and the recorded session that replays through them), so it is held to AVX2 too.
ifeq ($(shell uname -m),x86_64)
export OPENBLAS_CORETYPE ?= Haswell
export ONEDNN_MAX_CPU_ISA ?= AVX2
endif

# `make test`: the unit tests and the end-to-end ones that take seconds (the sim really steps in many of them);
# `make test-slow`: the end-to-end tests marked slow (studies, training, the FR3 on franka-sim, the browser, the
# closed-loop sessions). `.ci/run` runs both; `make test PYTEST_MARK=` runs everything at once.
PYTEST_MARK ?= not slow
test: $(VENV)/.installed
	HF_HUB_OFFLINE=1 MPLBACKEND=Agg $(VENV)/bin/pytest -q -m "$(PYTEST_MARK)" $(PYTEST_ARGS)

# ruff's rules chosen in pyproject.toml ([tool.ruff]), mypy strict on the core (pyproject.toml's [tool.mypy]) and
# non-strict on the plugins, robots and controllers (mypy-plugins.ini); .ci/run calls it before the tests
lint: $(VENV)/.installed
	$(VENV)/bin/ruff check .
	$(VENV)/bin/mypy
	$(VENV)/bin/mypy --config-file mypy-plugins.ini

test-slow: $(VENV)/.installed
	@$(MAKE) --no-print-directory test PYTEST_MARK=slow

# The recipes of the LILA and no-language models, by name (docs/lila.md, "Recipes"), each 15 demonstrations
# per task recorded to the expert's last waypoint:
# - paper-odd (the bundled models'): the paper's demonstrations and training (below), decoders odd in z
#   (lila-odd, nolang-odd: opposite inputs, opposite motions) and the stick mapped onto each task's latents
#   (--stick range);
# - paper: the paper's back off and repeat from home on the scene's usual layouts, trained at the original
#   release's 10 Hz with the paper's state noise 0.01 rad, the paper's decoders and stick scale;
# - paper-odd-varied: as paper-odd, the demonstrations from start postures varied about home and on layouts varied
#   twice as much as a session's (as ours);
# - paper-odd-noise: as paper-odd, trained with state noise 0.03 rad (as ours);
# - paper-odd-hand: as paper-odd, the decoders also reading the hand's state (--hand: closed or open), so a posture
#   passed empty-handed and again holding the object can move differently;
# - paper-tool: as paper-odd, the decoders' output the tool's motion (lila-tool, nolang-tool: learned with the
#   Panda's kinematics, driven through end-effector control's QP);
# - paper-tool-hand: as paper-tool, the decoders also reading the hand's state (--hand);
# - paper-tool-hand-wander: as paper-tool-hand, the expert's hand drifting off its path while it records
#   (scene.expert_wander=0.05 m/s), so the demonstrations pass beside the path too;
# - ours (the bundled models' until issue 32): this project's back-and-forth style, each from a start posture
#   varied about home, on layouts varied twice as much as a session's, state noise 0.03 rad, every window also run
#   backwards (--reverse: an input's opposite undoes its motion).
# RECIPE_ARCHS_x: the architectures trained as LILA and as no-language.
RECIPE ?= paper-odd
RECIPE_DEMOS_ours := --style lila --until done --set robot.reset_noise=0.1 --set scene.randomize=0.04
RECIPE_TRAIN_ours := --noise-std 0.03 --reverse
RECIPE_ARCHS_ours := lila nolang
RECIPE_DEMOS_paper := --style paper --until done
RECIPE_TRAIN_paper := --data-hz 10 --noise-std 0.01
RECIPE_ARCHS_paper := lila nolang
RECIPE_DEMOS_paper-odd := $(RECIPE_DEMOS_paper)
RECIPE_TRAIN_paper-odd := $(RECIPE_TRAIN_paper) --stick range
RECIPE_ARCHS_paper-odd := lila-odd nolang-odd
RECIPE_DEMOS_paper-odd-varied := $(RECIPE_DEMOS_paper) --set robot.reset_noise=0.1 --set scene.randomize=0.04
RECIPE_TRAIN_paper-odd-varied := $(RECIPE_TRAIN_paper-odd)
RECIPE_ARCHS_paper-odd-varied := $(RECIPE_ARCHS_paper-odd)
RECIPE_DEMOS_paper-odd-noise := $(RECIPE_DEMOS_paper)
RECIPE_TRAIN_paper-odd-noise := --data-hz 10 --noise-std 0.03 --stick range
RECIPE_ARCHS_paper-odd-noise := $(RECIPE_ARCHS_paper-odd)
RECIPE_DEMOS_paper-odd-hand := $(RECIPE_DEMOS_paper)
RECIPE_TRAIN_paper-odd-hand := $(RECIPE_TRAIN_paper-odd) --hand
RECIPE_ARCHS_paper-odd-hand := $(RECIPE_ARCHS_paper-odd)
RECIPE_DEMOS_paper-tool := $(RECIPE_DEMOS_paper)
RECIPE_TRAIN_paper-tool := $(RECIPE_TRAIN_paper-odd) --robot panda-bullet
RECIPE_ARCHS_paper-tool := lila-tool nolang-tool
RECIPE_DEMOS_paper-tool-hand := $(RECIPE_DEMOS_paper)
RECIPE_TRAIN_paper-tool-hand := $(RECIPE_TRAIN_paper-tool) --hand
RECIPE_ARCHS_paper-tool-hand := $(RECIPE_ARCHS_paper-tool)
RECIPE_DEMOS_paper-tool-hand-wander := $(RECIPE_DEMOS_paper) --set scene.expert_wander=0.05
RECIPE_TRAIN_paper-tool-hand-wander := $(RECIPE_TRAIN_paper-tool-hand)
RECIPE_ARCHS_paper-tool-hand-wander := $(RECIPE_ARCHS_paper-tool)
ifeq ($(RECIPE_DEMOS_$(RECIPE)),)
$(error RECIPE=$(RECIPE): give paper-odd, paper-odd-varied, paper-odd-noise, paper-odd-hand, paper-tool, paper-tool-hand, paper-tool-hand-wander, paper or ours)
endif
LILA_DEMOS = $(RECIPE_DEMOS_$(RECIPE))
LILA_TRAIN = $(RECIPE_TRAIN_$(RECIPE))
LILA_ARCHS = $(RECIPE_ARCHS_$(RECIPE))

# One seed's LILA and no-language models by RECIPE: $(call train-pair,DEMOS,SEED,OUT) trains OUT/lila, OUT/nolang
define train-pair
set -- $(LILA_ARCHS); for m in lila nolang; do \
  $(VENV)/bin/lila train --data $(1) --arch $$1 --latent-dim 2 $(LILA_TRAIN) --seed $(2) --out $(3)/$$m; shift; \
done
endef

# Held-out demonstrations (3 per task, seed 1000, by RECIPE) that pace and rank models: recorded once into $(DEMOS).
define held-out
test -f $(DEMOS)/held-out/index.json || \
  $(VENV)/bin/lila demos --scene breakfast --per-task 3 --seed 1000 $(LILA_DEMOS) --out $(DEMOS)/held-out
endef

# The bundled breakfast models (package data of the Panda plugin), regenerated from scratch and seeded: CANDIDATES
# seeds of LILA and no-language by RECIPE (seed k from its own demonstrations, recorded with seed k, into
# $(DEMOS)/seed-k), paced (`lila pace`: a full push at end-effector control's 0.15 m/s) and measured by `lila
# inspect` along held-out demonstrations (3 per task, seed 1000), and for each
# method the one it ranks first bundled (the rule in docs/lila.md, "Choosing a model"; never chosen by a study);
# imitation from 30 pure demonstrations with 3x noise. provenance.json fingerprints one demonstration of each
# dataset (tests/test_bundled_models.py re-records it) and keeps every candidate's ranking.
MODELS := robots/lila_panda_bullet/models
DEMOS := build/models
CANDIDATES ?= 5
# the bundled models and the study's seeds are driven by lila and nolang: a recipe of tool-space decoders has none
BUNDLED_RECIPE = @case "$(RECIPE)" in paper-tool*) echo "make $@: RECIPE=$(RECIPE)'s decoders are driven by \
  lila-tool / nolang-tool, not by the lila / nolang the bundled models and study seeds serve; use make recipe-seeds" >&2; exit 2;; esac
models: $(VENV)/.installed
	$(BUNDLED_RECIPE)
	@test $(CANDIDATES) -ge 2 || { echo "make models: CANDIDATES=$(CANDIDATES): give 2 or more (they are ranked)" >&2; exit 2; }
	@start=$$(date +%s); set -e; \
	rm -rf $(DEMOS); \
	for k in $$(seq 0 $$(( $(CANDIDATES) - 1 ))); do \
	  $(VENV)/bin/lila demos --scene breakfast --per-task 15 --seed $$k $(LILA_DEMOS) --out $(DEMOS)/seed-$$k/demos-lila; \
	  $(call train-pair,$(DEMOS)/seed-$$k/demos-lila,$$k,$(DEMOS)/seed-$$k); \
	  echo "make models: candidate $$k in $$(( $$(date +%s) - start )) s" >&2; \
	done; \
	$(held-out); \
	for m in lila nolang; do \
	  $(VENV)/bin/lila pace $(DEMOS)/seed-*/$$m --scene breakfast --demos $(DEMOS)/held-out --write; \
	  $(VENV)/bin/lila inspect $(DEMOS)/seed-*/$$m --scene breakfast --demos $(DEMOS)/held-out --json \
	    > $(DEMOS)/geometry-$$m.json; \
	done; \
	$(VENV)/bin/lila demos --scene breakfast --style il --per-task 30 --seed 1 --out $(DEMOS)/demos-il; \
	rm -rf $(MODELS)/imitation; \
	$(VENV)/bin/lila train --data $(DEMOS)/demos-il --arch imitation --seed 0 --out $(MODELS)/imitation; \
	$(PY) -m lila_data.provenance --bundle $(MODELS) $(DEMOS)/geometry-lila.json $(DEMOS)/geometry-nolang.json \
	  $(DEMOS)/demos-il; \
	echo "make models: $$(( $$(date +%s) - start )) s"

# More models of each learned method, for studies that measure methods rather than one model each
# (`lila study --model-seeds K`): folder seed-k (1 .. SEEDS-1) records its own demonstrations and trains, by the
# same recipe, with seed CANDIDATES+k-1 (imitation's demonstrations with 100+k), paced as `make models` paces, into
# $(SEED_DIR)/seed-k/{lila,nolang,imitation}: never one of `make models`' candidates, whose best is the study's
# seed 0, the bundled one.
SEEDS ?= 1
SEED_DIR ?= build/model-seeds
model-seeds: $(VENV)/.installed
	$(BUNDLED_RECIPE)
	@set -e; for k in $$(seq 1 $$(( $(SEEDS) - 1 ))); do \
	  start=$$(date +%s); dir=$(SEED_DIR)/seed-$$k; rm -rf $$dir; seed=$$(( $(CANDIDATES) + k - 1 )); \
	  $(VENV)/bin/lila demos --scene breakfast --per-task 15 --seed $$seed $(LILA_DEMOS) --out $$dir/demos-lila; \
	  $(VENV)/bin/lila demos --scene breakfast --style il --per-task 30 --seed $$(( 100 + k )) --out $$dir/demos-il; \
	  $(call train-pair,$$dir/demos-lila,$$seed,$$dir); \
	  $(held-out); \
	  $(VENV)/bin/lila pace $$dir/lila $$dir/nolang --scene breakfast --demos $(DEMOS)/held-out --write; \
	  $(VENV)/bin/lila train --data $$dir/demos-il --arch imitation --seed $$k --out $$dir/imitation; \
	  echo "make model-seeds: seed $$k in $$(( $$(date +%s) - start )) s"; \
	done

# A recipe judged by its control space before any study (docs/lila.md): SEEDS models each of LILA and no-language
# by RECIPE, seed k from its own demonstrations (seed k), into $(RECIPE_DIR)/RECIPE/seed-k/{lila,nolang}, then
# `lila inspect` of all of them with each one's geometry and the mean ± sd (geometry-lila.json, -nolang.json).
RECIPE_DIR ?= build/recipes
recipe-seeds: $(VENV)/.installed
	@set -e; out=$(RECIPE_DIR)/$(RECIPE); for k in $$(seq 0 $$(( $(SEEDS) - 1 ))); do \
	  start=$$(date +%s); dir=$$out/seed-$$k; rm -rf $$dir; \
	  $(VENV)/bin/lila demos --scene breakfast --per-task 15 --seed $$k $(LILA_DEMOS) --out $$dir/demos; \
	  $(call train-pair,$$dir/demos,$$k,$$dir); \
	  echo "make recipe-seeds: $(RECIPE) seed $$k in $$(( $$(date +%s) - start )) s"; \
	done; \
	for m in lila nolang; do \
	  $(VENV)/bin/lila inspect $$out/seed-*/$$m --scene breakfast --layouts 3 --json > $$out/geometry-$$m.json; \
	done; \
	echo "make recipe-seeds: $$out/geometry-lila.json, $$out/geometry-nolang.json"

clean:
	rm -rf $(VENV) build *.egg-info runs
