# quadcosim: build the FMUs, run the study, test.  `make help` lists the targets.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: help venv fmus test lint demo study ssp bench docs-figures readme clean robustness \
  docs-robustness

help:
	@echo "make demo          the paper study (make study) and its flight animation, results/paper/flight.gif"
	@echo "make study         the paper study: IDA-PBC, backstepping, Lee; figures, table, report in results/paper/"
	@echo "make venv          project-local .venv (uv) with quadcosim installed editable + dev extras"
	@echo "make fmus          build every FMU into fmus/ (FMI 2.0) and fmus/fmi3/ (FMI 3.0), validated;"
	@echo "                   those already built from the same sources are left as they are"
	@echo "make test          venv + fmus, then the whole test suite"
	@echo "make fuzz          the fuzz suite (tests/fuzz) with many more examples"
	@echo "make robustness    sweeps of both laws (seeds, mismatch, basin, tilt): results/robustness/"
	@echo "make ssp           fmus/paper_idapbc.ssp and fmus/paper_backstepping.ssp for other FMI tools"
	@echo "make bench         the performance benchmark (benchmarks/results.md)"
	@echo "make docs-robustness make robustness, then its verdicts and figures into docs/ and the README"
	@echo "make docs-figures  regenerate the figures and table committed under docs/ (and the README)"
	@echo "make readme        regenerate the docs' generated tables (interfaces, study table)"
	@echo "make lint          ruff"
	@echo "make clean         remove the venv, built FMUs and results"

venv: $(STAMP)

# uv rather than pip: it downloads in parallel and skips bytecode compilation (the times are in
# docs/performance.md); it is bootstrapped with the host's pip, or with ensurepip if that fails.
$(STAMP): pyproject.toml
	$(PYTHON) -m venv --without-pip $(VENV)
	$(PYTHON) -m pip --python $(PY) install --quiet --disable-pip-version-check uv \
	  || { $(PY) -m ensurepip --default-pip && $(PY) -m pip install --quiet uv; }
	$(VENV)/bin/uv pip install --quiet --python $(PY) -e '.[dev]'
	touch $@

# The project's FMUs, and the third law of examples/ (made with the controller scaffold).
EXAMPLE_CONTROLLERS := examples/lee_geometric/lee_geometric.py

# make fmus does nothing while fmus/.built is newer than every source an FMU bundles, the
# build code, pythonfmu and each FMU (a missing FMU counts as new); else the builder rebuilds
# only the FMUs whose GUID, the digest of their sources, is not that of the sources now.
FMU_SOURCES := $(shell find quadcosim plant controllers fmu_wrappers $(dir $(EXAMPLE_CONTROLLERS)) \
  -name '*.py' -o -name '*.c') Makefile $(wildcard $(VENV)/lib/python*/site-packages/pythonfmu*)
BLOCKS := QuadrotorPlant IdaPbcController BacksteppingController
FMU_FILES := $(foreach dir,fmus fmus/fmi3,$(foreach name,$(BLOCKS) ReferenceTrajectory \
  ForcePulses LeeGeometric,$(dir)/$(name).fmu)) $(BLOCKS:%=fmus/fmi3/arrays/%.fmu)

fmus: fmus/.built

fmus/.built: $(STAMP) $(FMU_SOURCES) $(FMU_FILES)
	$(PY) -m quadcosim.fmu_wrappers build --out fmus
	$(PY) -m quadcosim.fmu_wrappers build --out fmus $(EXAMPLE_CONTROLLERS)
	$(PY) -m quadcosim.fmu_wrappers build --fmi 3 --out fmus/fmi3
	$(PY) -m quadcosim.fmu_wrappers build --fmi 3 --out fmus/fmi3 $(EXAMPLE_CONTROLLERS)
	$(PY) -m quadcosim.fmu_wrappers build --fmi 3 --arrays --out fmus/fmi3/arrays
	touch $@

$(FMU_FILES): ;

# One worker per core; a module's tests stay on one worker, so its shared fixtures (the study,
# the benchmark's smoke run, the cross-tool runs) are computed once.
test: $(STAMP) fmus
	$(PY) -m pytest -q -n auto --dist loadscope

# The fuzz suite of make test with FUZZ_FACTOR (tests/fuzz/conftest.py) times the examples.
.PHONY: fuzz
fuzz: $(STAMP) fmus
	HYPOTHESIS_PROFILE=fuzz $(PY) -m pytest -q -p no:xdist tests/fuzz

lint: $(STAMP)
	$(PY) -m ruff check .

# The paper's two laws and the third of examples/, as the README's table compares them.
study: $(STAMP) fmus
	$(PY) -m quadcosim study --controller idapbc --controller backstepping \
	  --controller fmus/LeeGeometric.fmu --output results/paper

# A short GIF of the two runs of the study: 50 frames of 720 x 400 px.
demo: study
	$(PY) -m quadcosim animate results/paper/idapbc results/paper/backstepping \
	  -o results/paper/flight.gif --fps 10 --duration 5 --size 720x400

# Sizes: docs/sweeps.md; ROBUSTNESS="--seeds 64 --grid 21" makes them larger.
robustness: $(STAMP) fmus
	$(PY) -m quadcosim.orchestrator.studies.sweep.robustness --output results/robustness $(ROBUSTNESS)

ssp: $(STAMP) fmus
	$(PY) -m quadcosim export-ssp --controller idapbc -o fmus/paper_idapbc.ssp
	$(PY) -m quadcosim export-ssp --controller backstepping -o fmus/paper_backstepping.ssp

bench: $(STAMP) fmus ssp
	$(PY) -m quadcosim.benchmarks


docs-figures: demo
	mkdir -p docs/figures
	cp results/paper/*.png results/paper/flight.gif results/paper/table.md docs/figures/
	$(MAKE) readme

readme: $(STAMP) fmus
	$(PY) -m quadcosim.orchestrator.cli.doc_tables README.md fmus docs/figures/table.md \
	  docs/figures/robustness/summary.md
	$(PY) -m quadcosim.orchestrator.cli.doc_tables docs/results.md fmus docs/figures/table.md
	$(PY) -m quadcosim.orchestrator.cli.doc_tables docs/interfaces.md fmus

clean:
	rm -rf $(VENV) results build *.egg-info .pytest_cache .ruff_cache
	rm -f fmus/*.fmu fmus/*.ssp fmus/fmi3/*.fmu fmus/fmi3/arrays/*.fmu fmus/.built
	find . -name __pycache__ -type d -prune -exec rm -rf {} +

# The README's Robustness section: the verdicts of make robustness and two of its figures.
docs-robustness: robustness
	mkdir -p docs/figures/robustness
	cp results/robustness/summary.md docs/figures/robustness/
	cp results/robustness/basin/heatmap.png docs/figures/robustness/basin.png
	cp results/robustness/seeds/distributions.png docs/figures/robustness/seeds.png
	$(MAKE) readme
