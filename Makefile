# `make test` and `make run` work on a fresh clone: they create .venv and install into it.
VENV ?= .venv
PY := $(VENV)/bin/python
PIP := $(PY) -m pip --disable-pip-version-check -q
# The CPU build of torch available on this machine; an unpinned torch resolves to a multi-GB CUDA build.
TORCH ?= torch==2.13.0

.PHONY: run test clean

$(VENV)/.installed: pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PIP) install $(TORCH)
	$(PIP) install -e '.[dev]'
	touch $@

run: $(VENV)/.installed
	$(VENV)/bin/lila-run $(ARGS)

test: $(VENV)/.installed
	HF_HUB_OFFLINE=1 MPLBACKEND=Agg $(VENV)/bin/pytest -q $(PYTEST_ARGS)

clean:
	rm -rf $(VENV) build *.egg-info runs
