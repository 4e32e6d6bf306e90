# handoverlib: `make figures` and `make test` do all their own set-up on a fresh machine.
PYTHON  ?= python3.11
VENV    := .venv
PY      := $(VENV)/bin/python
PROFILE ?= default
STAMP   := $(VENV)/.installed

.PHONY: env test test-fast figures lab explore bench lock params-doc clean thesis-assets docs

## env: create .venv from environment.lock (once; again only when the lock's content changes)
env: $(STAMP)

$(STAMP): environment.lock pyproject.toml tools/lab-overrides.json
	@want=$$(sha256sum environment.lock | cut -d' ' -f1); \
	if [ ! -x $(PY) ] || [ "$$(cat $(VENV)/.lock-sha256 2>/dev/null)" != "$$want" ]; then \
		echo "creating $(VENV) from environment.lock"; \
		rm -rf $(VENV) && $(PYTHON) -m venv $(VENV) && \
		$(PY) -m pip install --disable-pip-version-check -q -r environment.lock && \
		echo "$$want" > $(VENV)/.lock-sha256; \
	fi
	$(PY) -m pip install --disable-pip-version-check -q --no-deps --no-build-isolation -e .
	@# JupyterLab opens notebooks/*.py (jupytext py:percent) as notebooks, not as text
	@mkdir -p $(VENV)/share/jupyter/lab/settings && cp tools/lab-overrides.json $(VENV)/share/jupyter/lab/settings/overrides.json
	@touch $@

## test: the import layers (import-linter, pyproject.toml), then the whole test suite (real-data tests
##       skip with a reason when ../shared/thesis-data is absent)
test: env
	$(VENV)/bin/lint-imports
	$(PY) -m pytest

## test-fast: the suite without the end-to-end tests (notebooks, JupyterLab, Voila, report page)
test-fast: env
	$(PY) -m pytest -m "not slow"

## figures: run every notebook headless for PROFILE (default: default) into reports/$(PROFILE)/; for the
##          default profile, its headline results into docs/results.md and the README
##          (notebooks whose inputs are unchanged are skipped; FORCE=1 runs them all)
figures: env
	$(VENV)/bin/handover figures --profile $(PROFILE) $(if $(filter 1 yes true,$(FORCE)),--force,)
	@# the default profile's headline numbers -> docs/results.md, docs/results.json and the README's table
	$(if $(filter default,$(PROFILE)),$(VENV)/bin/handover results --profile default,)

## docs: the documentation site -> docs/_build/html/index.html (Sphinx, numpydoc, PyData theme; warnings are
##       errors): the user guide, the API reference, and the ci profile's notebooks as make figures executed them
docs: env
	$(VENV)/bin/handover figures --profile ci
	rm -rf docs/notebooks-ci && mkdir -p docs/notebooks-ci && cp reports/ci/*.ipynb docs/notebooks-ci/
	$(VENV)/bin/sphinx-build -W --keep-going -q -b html docs docs/_build/html
	@echo "docs: docs/_build/html/index.html"

## thesis-assets: download the thesis's published assets (checksums verified) into data/thesis-assets/
thesis-assets: env
	$(VENV)/bin/handover assets --out data/thesis-assets

## lab: JupyterLab on the repository; notebooks/*.py open as notebooks (jupytext), saved without outputs
lab: env
	$(VENV)/bin/jupyter lab --notebook-dir=.

## explore: the cluster explorer (notebook 05) for PROFILE as a page of its own, no code shown:
##          Voila on http://localhost:$(EXPLORE_PORT)/ (EXPLORE_PORT ?= 8866; Ctrl-C stops it).
##          The page's notebook is written to reports/explore/$(PROFILE)/ with PROFILE injected.
EXPLORE_PORT ?= 8866
explore: env
	$(VENV)/bin/handover explore --profile $(PROFILE) --port $(EXPLORE_PORT)

## bench: per-frame extraction against the thesis's detection path, as a ratio
bench: env
	$(PY) benchmarks/bench.py frame
	$(PY) benchmarks/bench.py extract --profile $(PROFILE)

## params-doc: regenerate the key tables of params/README.md from the profile schema
params-doc: env
	$(PY) tools/write_params_readme.py

## lock: re-pin environment.lock from the current venv (after adding a dependency by hand)
lock: env
	$(PY) -m pip freeze --exclude-editable | sed 's/^torch==\(.*\)+cpu$$/torch==\1/' > environment.lock.new
	@echo "review environment.lock.new, then move it over environment.lock"

## clean: remove reports, generated data and caches (the venv stays; rm -rf .venv for that)
clean:
	rm -rf reports data .pytest_cache build *.egg-info docs/_build docs/api docs/notebooks-ci
	find . -name __pycache__ -prune -exec rm -rf {} +
