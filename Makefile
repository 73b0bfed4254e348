# Set-up and checks. `make test` and `make paper` each create .venv on first use, build the
# release wheel once (one abi3 wheel for CPython >= 3.10, in target/wheels) and pip-install
# it into .venv, so that pytest runs against what users install; cargo tests reuse the build.
VENV    := .venv
PY      := $(abspath $(VENV))/bin/python
STAMP   := $(VENV)/.installed
# cargo and maturin must agree on the interpreter, or each rebuilds pyo3 for the other.
export PYO3_PYTHON := $(PY)
export VIRTUAL_ENV := $(abspath $(VENV))
PYTHON3 ?= python3
OUT     ?= paper-out

.PHONY: all build lint test test-rust test-python checks paper bench clean

all: build

$(STAMP): pyproject.toml
	$(PYTHON3) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q "maturin>=1.16,<2" "numpy>=1.24" "scipy>=1.11" "pytest>=8" "hypothesis>=6" "matplotlib>=3.7" "dask[distributed]>=2024.1" "pytest-xdist>=3"
	touch $@

WHEELS  := target/wheels

build: $(STAMP)
	rm -f $(WHEELS)/lcorom-*.whl
	$(OWN_JOBS) $(VENV)/bin/maturin build --release --quiet --out $(WHEELS)
	$(PY) -m pip install --quiet --force-reinstall --no-deps $(WHEELS)/lcorom-*.whl

# Formatting and clippy (warnings are errors; the allowed lints are listed in Cargo.toml),
# also of rom-core without its optional parts; the declared rust-version against Cargo.lock.
# Clippy has a target directory of its own, so that it can run beside the build (cargo
# locks a target directory for one command at a time).
LINT_TARGET := target/lint
# Cargo and maturin run with a jobserver of their own, not make's: under `make -j2` two
# cargo commands would otherwise share two job slots, and the release build would lose
# the parallel code generation of its largest crates.
OWN_JOBS := env -u MAKEFLAGS -u MFLAGS -u CARGO_MAKEFLAGS
lint:
	@if cargo fmt --version >/dev/null 2>&1; then cargo fmt --all --check; \
	else echo "lint: rustfmt is not installed; skipped"; fi
	@if cargo clippy --version >/dev/null 2>&1; then \
		$(OWN_JOBS) CARGO_TARGET_DIR=$(LINT_TARGET) cargo clippy --release --workspace --all-targets --quiet -- -D warnings && \
		$(OWN_JOBS) CARGO_TARGET_DIR=$(LINT_TARGET) cargo clippy --release -p rom-core --no-default-features --quiet -- -D warnings; \
	else echo "lint: clippy is not installed; skipped"; fi
	@$(PYTHON3) .ci/msrv.py

# rom-core's tests in the same feature resolution as the extension (rom-py selected too,
# the benchmarks' criterion left out), so that they reuse its release build. `--tests`
# builds the test targets only: the examples that are not tests are compiled by clippy's
# `--all-targets` check in `lint` and need no release build here.
CARGO_TEST = $(OWN_JOBS) cargo test --release --workspace --exclude rom-bench
test-rust: $(STAMP)
	$(CARGO_TEST) --tests
	$(CARGO_TEST) --doc

# Two worker processes, each test file on one of them (module fixtures are computed once).
PYTEST := $(PY) -m pytest -q -n 2 --dist loadfile
test-python: build
	$(PYTEST)

# The build and the tests, one after the other.
checks: build
	$(CARGO_TEST) --tests
	$(CARGO_TEST) --doc
	$(PYTEST)

# The lint runs beside the build and the tests: the release build compiles its last crates
# one after the other and leaves one of two cores idle for most of its time.
test: $(STAMP)
	$(MAKE) --no-print-directory -j2 --output-sync=target lint checks

paper: build
	$(PY) -m lcorom paper --out $(OUT)

bench: build
	cargo bench
	$(PY) benches/python_vs_scipy.py
	$(PY) benches/dense_output.py

clean:
	rm -rf $(VENV) target
