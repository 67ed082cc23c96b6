# mechanopore — every target sets up what it needs (idempotent; nothing installed by hand).
#   make study     virtual environment + release build + the paper's study and its report
#   make example   the default example: developed Poiseuille flow in the straight 300 x 40 channel
#   make test      the same set-up, then rustfmt, clippy, ruff, cargo test and pytest
#   make validate  the long physics validation runs (pytest -m validation), values listed at the end
#   make bench     engine vs LAMMPS benchmark (bench/RESULTS.md)
#   make sweep     the example width sweep (examples/sweep_width.toml) and its report
#                  (MAX_STRAIN=0.5 adds the best width under that viability limit)
#   make lock      re-resolve pyproject.toml's dependencies and pin them in constraints.txt

PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.deps-stamp
# pytest workers (pytest-xdist) of `make test` and `make validate`: one per CPU; tests/conftest.py
# keeps the tests that share a module-scoped fixture on one worker
TEST_WORKERS ?= auto
# the one list of Python dependencies is pyproject.toml's (runtime + the dev and cluster extras);
# constraints.txt pins every package to the versions that passed the tests (`make lock` refreshes it)
REQS   := $(VENV)/requirements.txt
LIST_DEPS := import tomllib; p = tomllib.load(open("pyproject.toml", "rb"))["project"]; \
	print("\n".join(p["dependencies"] + [d for e in ("dev", "cluster") for d in p["optional-dependencies"][e]]))

.PHONY: setup build study sweep example test validate bench fmt lint clean lock

# The extension's Rust build runs beside the pip install: one after the other they took 32 and
# 38 s of a fresh clone's set-up on 2 cores, side by side 48 (2026-12-24). cargo builds what
# `maturin develop` builds, with the environment maturin 1.x gives it (the PYO3_* variables), so
# that maturin then finds every crate fresh; with another maturin's environment it rebuilds the
# PyO3 crates (slower, never wrong). SIGINT is restored for it (a background job of a
# non-interactive shell ignores it), so that Ctrl-C stops it with the rest.
PYO3_SIGNATURE := import sys, struct; v = sys.version_info; \
	print(sys.implementation.name + "-%d.%d-%dbit" % (v[0], v[1], 8 * struct.calcsize("P")))
PREBUILD = PYO3_BUILD_EXTENSION_MODULE=1 PYO3_PYTHON=$(abspath $(PY)) \
	PYTHON_SYS_EXECUTABLE=$(abspath $(PY)) PYO3_ENVIRONMENT_SIGNATURE=$$($(PY) -c '$(PYO3_SIGNATURE)') \
	env --default-signal=INT cargo build --release -q --lib --features extension-module \
	--manifest-path crates/mechanopore-py/Cargo.toml

$(STAMP): Makefile pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(PREBUILD) & cargo=$$!; \
	$(PY) -m pip install -q --upgrade pip && \
	$(PY) -c '$(LIST_DEPS)' > $(REQS) && \
	$(PY) -m pip install -q -r $(REQS) -c constraints.txt; pip=$$?; \
	wait $$cargo || echo "(the Rust build failed: maturin builds it again below)"; exit $$pip
	touch $@

# re-resolve pyproject.toml's dependencies to their newest versions in a scratch environment and
# pin them in constraints.txt (then run `make test` and commit both)
lock:
	rm -rf .venv-lock
	$(PYTHON) -m venv .venv-lock
	.venv-lock/bin/python -m pip install -q --upgrade pip
	.venv-lock/bin/python -c '$(LIST_DEPS)' > .venv-lock/requirements.txt
	.venv-lock/bin/python -m pip install -q -r .venv-lock/requirements.txt
	{ sed -n '1,3p' constraints.txt; .venv-lock/bin/python -m pip freeze | grep -v '^#\|^-e'; } > constraints.new
	mv constraints.new constraints.txt
	rm -rf .venv-lock

setup: $(STAMP)

build: setup
	$(VENV)/bin/maturin develop --release -q

study: build
	$(VENV)/bin/mechanopore study paper --out study --jobs 2
	@echo "report: study/report/report.html"

sweep: build
	$(VENV)/bin/mechanopore sweep examples/sweep_width.toml --out sweeps/width --jobs 2 \
	    $(if $(wildcard study/study.json),--reuse study)
	$(VENV)/bin/mechanopore report sweeps/width $(if $(MAX_STRAIN),--max-strain $(MAX_STRAIN))
	@echo "report: sweeps/width/report.html"

example: build
	$(VENV)/bin/mechanopore run examples/poiseuille.toml --out runs/poiseuille --no-progress
	@echo "outputs: runs/poiseuille (thermo.csv, fields.npz, trajectory.gsd, summary.json)"

lint: setup
	cargo fmt --all --check
	cargo clippy --workspace --all-targets --release -- -D warnings
	$(VENV)/bin/ruff check python tests bench
	$(VENV)/bin/ruff format --check python tests bench

test: build lint
	cargo test -p mechanopore-core --release
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadgroup

validate: build
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadgroup -m validation

bench: build
	$(VENV)/bin/mechanopore bench --threads 1,2 --steps 1000

fmt: setup
	cargo fmt --all
	$(VENV)/bin/ruff format python tests bench
	$(VENV)/bin/ruff check --fix python tests bench

clean:
	rm -rf target $(VENV) runs
