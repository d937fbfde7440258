# quadcosim: build the FMUs, run the study, test.  `make help` lists the targets.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: help venv fmus test lint demo study ssp bench docs-figures readme clean robustness bench-sweep

help:
	@echo "make demo          the paper study: both controllers, figures, table, report in results/paper/"
	@echo "make venv          project-local .venv (uv) with quadcosim installed editable + dev extras"
	@echo "make fmus          build every FMU into fmus/ and validate it"
	@echo "make test          venv + fmus, then the whole test suite"
	@echo "make robustness    sweeps of both laws (seeds, mismatch, basin, tilt): results/robustness/"
	@echo "make ssp           fmus/paper_idapbc.ssp and fmus/paper_backstepping.ssp for other FMI tools"
	@echo "make bench         the performance benchmark (benchmarks/results.md)"
	@echo "make bench-sweep   the sweep benchmark: scaling, overhead, memory (benchmarks/sweep_results.md)"
	@echo "make docs-figures  regenerate the figures and table committed under docs/ (and the README)"
	@echo "make readme        regenerate the README's interface tables from the built FMUs"
	@echo "make lint          ruff"
	@echo "make clean         remove the venv, built FMUs and results"

venv: $(STAMP)

# uv installs the ~40 wheels in about 4 s where pip takes about 35 (downloads in parallel, no
# bytecode compilation); it is bootstrapped with the host's pip, or with ensurepip if that fails.
$(STAMP): pyproject.toml
	$(PYTHON) -m venv --without-pip $(VENV)
	$(PYTHON) -m pip --python $(PY) install --quiet --disable-pip-version-check uv \
	  || { $(PY) -m ensurepip --default-pip && $(PY) -m pip install --quiet uv; }
	$(VENV)/bin/uv pip install --quiet --python $(PY) -e '.[dev]'
	touch $@

fmus: $(STAMP)
	$(PY) -m quadcosim.fmu_wrappers build --out fmus

# One worker per core; a module's tests stay on one worker, so its shared fixtures (the study,
# the benchmark's smoke run, the cross-tool runs) are computed once.
test: $(STAMP) fmus
	$(PY) -m pytest -q -n auto --dist loadscope

lint: $(STAMP)
	$(PY) -m ruff check .

demo study: $(STAMP) fmus
	$(PY) -m quadcosim study --output results/paper

# Sizes: docs/sweeps.md; ROBUSTNESS="--seeds 64 --grid 21" makes them larger.
robustness: $(STAMP) fmus
	$(PY) -m quadcosim.orchestrator.studies.sweep.robustness --output results/robustness $(ROBUSTNESS)

ssp: $(STAMP) fmus
	$(PY) -m quadcosim export-ssp --controller idapbc -o fmus/paper_idapbc.ssp
	$(PY) -m quadcosim export-ssp --controller backstepping -o fmus/paper_backstepping.ssp

bench: $(STAMP) fmus ssp
	$(PY) benchmarks/bench.py

bench-sweep: $(STAMP) fmus
	$(PY) benchmarks/sweep_bench.py

docs-figures: demo
	mkdir -p docs/figures
	cp results/paper/*.png results/paper/table.md docs/figures/
	$(MAKE) readme

readme: $(STAMP) fmus
	$(PY) -m quadcosim.orchestrator.cli.readme_tables README.md fmus docs/figures/table.md
	$(PY) -m quadcosim.orchestrator.cli.readme_tables docs/importing.md fmus

clean:
	rm -rf $(VENV) results build *.egg-info .pytest_cache .ruff_cache
	rm -f fmus/*.fmu fmus/*.ssp
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
