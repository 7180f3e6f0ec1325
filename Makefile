# adacorl: `make demo`, `make test`, `make bench` each work on a fresh machine.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.deps-stamp
export VIRTUAL_ENV := $(abspath $(VENV))
export PATH := $(abspath $(VENV))/bin:$(HOME)/.cargo/bin:$(PATH)

.PHONY: all install build browser postgres demo test test-rust test-python lint bench fuzz clean

all: build

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip

# Python dependencies: the ranges of pyproject.toml at the exact versions of constraints.txt,
# installed once per change of either.
$(STAMP): pyproject.toml constraints.txt | $(PY)
	$(PY) -m pip install --quiet -c constraints.txt maturin
	$(PY) tools/install_deps.py test envs dask data study overcooked
	touch $(STAMP)

install: $(STAMP)

# Build the extension in release mode and install the package in editable form.
# Rebuilt only when a Rust source, a manifest or the dependencies changed (so `make demo`
# twice builds once); maturin's and pip's output goes to .venv/build.log unless it fails.
BUILT   := $(VENV)/.build-stamp
SOURCES := $(shell find crates -name '*.rs' -o -name Cargo.toml) Cargo.toml Cargo.lock pyproject.toml

$(BUILT): $(STAMP) $(SOURCES)
	@echo "building the Rust extension (release; log in $(VENV)/build.log)"
	@$(VENV)/bin/maturin develop --release --quiet >$(VENV)/build.log 2>&1 || \
	  { cat $(VENV)/build.log; exit 1; }
	@$(PY) -c "import adacorl._core" || (echo "the extension did not build"; exit 1)
	@touch $(BUILT)

build: $(BUILT)
	@$(PY) -c "import adacorl._core" 2>/dev/null || { rm -f $(BUILT); $(MAKE) --no-print-directory $(BUILT); }

demo: build
	$(VENV)/bin/adacorl demo

lint:
	cargo fmt --all -- --check
	cargo clippy --workspace --all-targets -- -D warnings

test-rust:
	cargo test --workspace --quiet

# The report's browser test drives the system's Chromium (browser downloads cannot work
# here); installed from the system's packages when missing and we may.
browser:
	@command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1 || \
	  { [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1 && \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; } || \
	  { echo "the report's browser test needs Chromium: install the system package 'chromium'"; exit 1; }

# The study's PostgreSQL test starts a server of the system's PostgreSQL (initdb, pg_ctl).
postgres:
	@command -v pg_ctl >/dev/null 2>&1 || ls /usr/lib/postgresql/*/bin/pg_ctl >/dev/null 2>&1 || \
	  { [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1 && \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq postgresql >/dev/null; } || \
	  { echo "the study's PostgreSQL test needs PostgreSQL: install the system package 'postgresql'"; exit 1; }

test-python: build browser postgres
	$(PY) -m pytest

test: build lint test-rust test-python

# The property-based suites (tests/test_property_*.py) with many examples.
fuzz: build
	HYPOTHESIS_PROFILE=fuzz $(PY) -m pytest -q tests/test_property_*.py

bench: build
	$(PY) tools/install_deps.py bench
	$(PY) benchmarks/run_all.py

clean:
	rm -rf target $(VENV) python/adacorl/*.so
