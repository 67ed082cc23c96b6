# mechanopore — every target sets up what it needs (idempotent; nothing installed by hand).
#   make study     virtual environment + release build + the paper's study and its report
#   make example   the default example: developed Poiseuille flow in the straight 300 x 40 channel
#   make test      the same set-up, then rustfmt, clippy, ruff, cargo test and pytest
#   make validate  the long physics validation runs (pytest -m validation)
#   make bench     engine vs LAMMPS benchmark (bench/RESULTS.md)
#   make sweep     the example width sweep (examples/sweep_width.toml) and its report
#                  (MAX_STRAIN=0.5 adds the best width under that viability limit)

PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.deps-stamp
DEPS   := "maturin>=1.7,<2" "numpy>=1.24" "scipy>=1.10" "matplotlib>=3.7" "pydantic>=2.5,<3" \
          "tomli-w>=1.0" "typer>=0.12" "rich>=13" "gsd>=3" "pandas>=2" "pytest>=7" "ruff>=0.4" \
          "imageio>=2.30" "imageio-ffmpeg>=0.4.9" \
          "dask[distributed]>=2024.1"

.PHONY: setup build study sweep example test validate bench fmt lint clean

$(STAMP): Makefile pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q $(DEPS)
	touch $@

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
	$(PY) -m pytest -q

validate: build
	$(PY) -m pytest -q -m validation

bench: build
	$(VENV)/bin/mechanopore bench --threads 1,2 --steps 1000

fmt: setup
	cargo fmt --all
	$(VENV)/bin/ruff format python tests bench
	$(VENV)/bin/ruff check --fix python tests bench

clean:
	rm -rf target $(VENV) runs
