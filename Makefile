# dpmval: every target sets itself up on a fresh Debian machine (venv, pip, openfoam).
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
RESULTS ?= results
REPORTS ?= reports
DPMVAL := $(BIN)/dpmval

# command=package pairs: what each group of targets needs from Debian
DEBS_SOLVER := DPMFoam=openfoam
# the report's PDF is Chromium's print of the HTML (a matplotlib PDF when it is missing)
DEBS_REPORT := chromium=chromium
# tests also render the report (screenshot, PDF pages) and start a one-node SLURM
DEBS_TEST   := $(DEBS_SOLVER) $(DEBS_REPORT) pdftoppm=poppler-utils

.PHONY: setup venv openfoam test validate validate-full report bench lint clean

setup: venv openfoam

venv: $(STAMP)

$(STAMP): pyproject.toml setup.py
	PYTHON=$(PYTHON) tools/ensure-debian-packages py:ensurepip=python3-venv
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[dev]'
	touch $@

openfoam:
	tools/ensure-debian-packages $(DEBS_SOLVER)

## make test: the whole test suite against the real DPMFoam (CI runs this)
# two workers, a test file each (pytest-xdist, --dist loadfile): most solver tests are one
# process, so one worker leaves a core idle; a file's module fixtures (the Ergun sweep, the
# SLURM node) are built once, in one worker. TEST_WORKERS=0 runs them in this process.
TEST_WORKERS ?= 2
test: venv
	tools/ensure-debian-packages $(DEBS_TEST)
	$(BIN)/python -m pytest -n $(TEST_WORKERS) --dist loadfile

# the exit code's verdict: baseline (DPMFoam v1912's known deviations, README "Two
# verdicts") or paper (any failure against the paper/theory)
GATE ?= baseline

## make validate: every validation at its quick profile, then the report (~11 min)
validate: setup
	-tools/ensure-debian-packages $(DEBS_REPORT)
	$(DPMVAL) validate --profile quick --results $(RESULTS) --reports $(REPORTS) --gate $(GATE)

## make validate-full: the paper's exact set-up (meant for a cluster; hours to days)
validate-full: setup
	-tools/ensure-debian-packages $(DEBS_REPORT)
	$(DPMVAL) validate --profile paper --results $(RESULTS) --reports $(REPORTS) --gate $(GATE)

report: venv
	-tools/ensure-debian-packages $(DEBS_REPORT)
	$(DPMVAL) report --results $(RESULTS) --out $(REPORTS)

bench: setup
	-tools/ensure-debian-packages perf=linux-perf
	$(DPMVAL) bench all --out $(RESULTS)/bench

lint: venv
	$(BIN)/ruff check dpmval tests
	$(BIN)/mypy

clean:
	rm -rf runs $(RESULTS) .pytest_cache  # the result cache: `dpmval cache prune`
