# Quick start: `make demo` then `make test`. Everything runs in .venv (created on demand).
PYTHON ?= python3.11
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: install demo test lint docs wheel multirate-front-1e-7 multirate-front-1e-8 fig12-4b-1e-8 validate fault cluster cluster-up cluster-down bench convergence viscosity claims multirate-front clean

$(STAMP): pyproject.toml
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "need $(PYTHON) (or make PYTHON=python3)"; exit 1; }
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	-$(BIN)/lmpflow plugin  # the lmpflow/hooke pair style; without a compiler runs fall back to pair granular
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/lmpflow demo --out runs/demo

test: $(STAMP)
	$(BIN)/python -m pytest -q

# Lint (ruff: pyflakes, pycodestyle, import order, 100 columns) and types (mypy on lmpflow/)
lint: $(STAMP)
	$(BIN)/ruff check lmpflow tests analysis
	$(BIN)/mypy

# The documentation site (mkdocs.yml: docs/guide, the README, reference pages written from the
# code) into build/site, warnings as errors; open build/site/index.html
$(VENV)/.docs-installed: pyproject.toml $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[docs]'
	touch $@
docs: $(VENV)/.docs-installed
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict

# The wheel built and installed in a clean venv outside the checkout (2-3 min; in .ci/run)
wheel: $(STAMP)
	.ci/wheel.sh $(BIN)/python

validate: $(STAMP)
	$(BIN)/python -m pytest -q -m validate -o addopts=''

# A one-node Slurm cluster on this machine (root: installs slurm-wlm and munge with apt) and
# the tests that submit to it (they also run in `make test`, starting the cluster themselves)
cluster-up:
	cluster/slurm.sh start
cluster-down:
	cluster/slurm.sh stop
cluster: $(STAMP)
	cluster/slurm.sh start
	SLURM_CONF=$${LMPFLOW_SLURM_DIR:-/tmp/lmpflow-slurm}/slurm.conf \
		$(BIN)/python -m pytest -q -m cluster -s tests/test_cluster.py; rc=$$?; \
	cluster/slurm.sh stop; exit $$rc

# Fault injection (minutes): fuzzing, corruption, kill -9 + resume, signals, readers beside a
# writer, damaged read-side inputs, Slurm scripts, large requests; rewrites RELIABILITY.md
FAULT := runs/fault
fault: $(STAMP)
	mkdir -p $(FAULT) && rm -f $(FAULT)/cases.jsonl
	LMPFLOW_FAULT_LOG=$(FAULT)/cases.jsonl $(BIN)/python -m pytest -q -o addopts='' \
		--junitxml $(FAULT)/junit.xml tests/test_fault.py tests/test_resume.py \
		tests/test_fault_studies.py tests/test_fault_readside.py tests/test_data_safety.py \
		tests/test_signals.py tests/test_estimate.py; rc=$$?; \
	$(BIN)/python analysis/fault_report.py --log $(FAULT)/cases.jsonl \
		--junit $(FAULT)/junit.xml --out RELIABILITY.md; exit $$rc

bench: $(STAMP)
	$(BIN)/python analysis/bench_core.py --out BENCHMARKS.md
	-command -v valgrind >/dev/null || apt-get install -y -q valgrind >/dev/null 2>&1
	$(BIN)/python analysis/bench_overhead.py --append BENCHMARKS.md  # ~60 min, resumes
	$(BIN)/python analysis/bench_store.py --read --append BENCHMARKS.md  # 2 min; adds a line
	$(BIN)/python analysis/bench_analysis.py --out BENCHMARKS.md
	$(BIN)/lmpflow bench stability --append BENCHMARKS.md
	-command -v liggghts >/dev/null || apt-get install -y -q liggghts >/dev/null 2>&1
	$(BIN)/lmpflow bench speed --append BENCHMARKS.md
	$(BIN)/python analysis/timer_breakdown.py --append BENCHMARKS.md
	$(BIN)/python analysis/kernel_bound.py --append BENCHMARKS.md
	$(BIN)/python analysis/scaling_model.py --append BENCHMARKS.md
	$(BIN)/lmpflow bench accuracy --append BENCHMARKS.md
	$(BIN)/lmpflow bench convergence --from-csv --append BENCHMARKS.md
	$(BIN)/python analysis/unload_cj.py --append BENCHMARKS.md
	$(BIN)/python analysis/viscosity_claim.py --from-csv --append BENCHMARKS.md
	$(BIN)/python analysis/sections.py --append BENCHMARKS.md $(SECTIONS)

# Sections written by their own (long) scripts, each naming its command; `make bench` gathers them
SECTIONS := benchmarks/resources/resources.md benchmarks/resources/steps.md \
	benchmarks/gas/gas_speed.md \
	benchmarks/mercury/two_particle.md benchmarks/mercury/packing.md \
	benchmarks/mercury/causes.md benchmarks/mercury/ratedrop.md benchmarks/ratedrop/ratedrop.md \
	benchmarks/ratedrop/units.md \
	benchmarks/multirate/first_case.md benchmarks/multirate/front.md \
	benchmarks/mercury/rattler.md benchmarks/noise/seed_spread.md benchmarks/reading/timings.md \
	benchmarks/multirate/lead.md benchmarks/multirate/fig12_3_chapter_rates.md \
	benchmarks/multirate/undershoot_miss.md benchmarks/multirate/factor_1e-8.md \
	benchmarks/kt/multirate_1e-8.md

# The multi-rate window's validation front (issue 28 item 2: ~90 CPU min; resumable)
multirate-front: $(STAMP)
	$(BIN)/python benchmarks/multirate/validate.py

# The multi-rate front at target 1e-7 (N = 1000, seed 1; one simulation at a time, resumable;
# the full 1e-7 reference window alone is ~75 CPU min)
multirate-front-1e-7: $(STAMP)
	nice -n 5 $(BIN)/python benchmarks/multirate/validate.py --target 1e-7 --factors 10 \
		--lead-time 30 --seeds 1 --jobs 1
	$(BIN)/python benchmarks/multirate/lead.py
	$(BIN)/python benchmarks/multirate/fig12_3_chapter_rates.py

# The 1e-8 multi-rate windows, without the full 1e-8 windows (~14 CPU h each): from the 1e-7
# front's full windows (10x; run multirate-front-1e-7 first, ~75 CPU min a mu) and from the
# 1e-6 fast passes (100x; shared with the 1e-7 studies where the checkpoints agree)
multirate-front-1e-8: $(STAMP)
	nice -n 5 $(BIN)/python benchmarks/multirate/validate.py --target 1e-8 --factors 10,100 \
		--lead-time 30 --seeds 1 --jobs 1 --no-reference
	$(BIN)/python benchmarks/multirate/factor_1e-8.py
	$(BIN)/python benchmarks/multirate/fig12_3_chapter_rates.py

# Figure 12.4(b) at 1e-8 from 100x passes (mu = 0.1, five k_t; ~2.4 CPU h at N = 1000;
# resumable), then its events for the claims and docs/fig12_4b_1e-8.png
fig12-4b-1e-8: $(STAMP)
	nice -n 5 $(BIN)/lmpflow multirate fig12_4b_1e-8_f100 --out runs/multirate/fig12_4b_1e-8_f100
	$(BIN)/python benchmarks/kt/multirate_1e-8.py

# The chapter's claims with verdicts (seconds; reads the committed CSVs under benchmarks/)
claims: $(STAMP)
	$(BIN)/lmpflow claims --out docs/claims.md --csv docs/claims.csv

# The rate ladder (hours of CPU; resumable): runs every phase, rewrites benchmarks/convergence/
convergence: $(STAMP)
	$(BIN)/lmpflow bench convergence --phase fast --phase mid --phase slow --phase finite --phase front --phase front4096 --phase unload

# Figure 12.5's viscosity claim in both readings (about 20 min of CPU; reuses finished runs)
viscosity: $(STAMP)
	$(BIN)/python analysis/viscosity_claim.py

clean:
	rm -rf $(VENV) runs build dist *.egg-info
