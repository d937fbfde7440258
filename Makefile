# quadcosim: build the FMUs, run the study, test.  `make help` lists the targets.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: help venv fmus test lint demo study ssp bench docs-figures clean

help:
	@echo "make venv    project-local .venv with quadcosim installed editable (+ dev extras)"
	@echo "make fmus    build every FMU into fmus/ and validate it"
	@echo "make test    venv + fmus, then the whole test suite"
	@echo "make lint    ruff"
	@echo "make clean   remove the venv, built FMUs and results"

venv: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -e '.[dev]'
	touch $@

fmus: $(STAMP)
	$(PY) -m fmu_wrappers build --out fmus

test: $(STAMP) fmus
	$(PY) -m pytest -q

lint: $(STAMP)
	$(PY) -m ruff check .

clean:
	rm -rf $(VENV) results build *.egg-info .pytest_cache .ruff_cache
	rm -f fmus/*.fmu fmus/*.ssp
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
