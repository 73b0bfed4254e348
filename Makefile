# Set-up and checks. `make test` and `make paper` each create .venv on first use, build the
# release wheel once (one abi3 wheel for CPython >= 3.10, in target/wheels) and pip-install
# it into .venv, so that pytest runs against what users install; cargo tests reuse the build.
VENV    := .venv
PY      := $(abspath $(VENV))/bin/python
TOOLS   := $(VENV)/.maturin
STAMP   := $(VENV)/.installed
# cargo and maturin must agree on the interpreter, or each rebuilds pyo3 for the other.
export PYO3_PYTHON := $(PY)
export VIRTUAL_ENV := $(abspath $(VENV))
PYTHON3 ?= python3
OUT     ?= paper-out

.PHONY: all build wheel lint test test-rust test-python paper bench clean

all: build

# The venv with the build tool, then the packages that the module, its tests and the
# paper's figures use.
$(TOOLS): pyproject.toml
	$(PYTHON3) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q "maturin>=1.16,<2"
	touch $@

$(STAMP): $(TOOLS)
	$(PY) -m pip install -q "numpy>=1.24" "scipy>=1.11" "pytest>=8" "hypothesis>=6" "matplotlib>=3.7" "dask[distributed]>=2024.1" "pytest-xdist>=3"
	touch $@

WHEELS  := target/wheels

# The packages download and install while the wheel compiles (two jobs; cargo keeps its
# own parallelism rather than sharing make's two job slots).
build: $(TOOLS)
	$(MAKE) --no-print-directory -j2 $(STAMP) wheel
	$(PY) -m pip install --quiet --force-reinstall --no-deps $(WHEELS)/lcorom-*.whl

wheel: $(TOOLS)
	rm -f $(WHEELS)/lcorom-*.whl
	env -u MAKEFLAGS -u MFLAGS $(VENV)/bin/maturin build --release --quiet --out $(WHEELS)

# Formatting and clippy (warnings are errors; the allowed lints are listed in Cargo.toml),
# also of rom-core without its optional parts; the declared rust-version against Cargo.lock.
lint:
	@if cargo fmt --version >/dev/null 2>&1; then cargo fmt --all --check; \
	else echo "lint: rustfmt is not installed; skipped"; fi
	@if cargo clippy --version >/dev/null 2>&1; then \
		cargo clippy --release --workspace --all-targets --quiet -- -D warnings && \
		cargo clippy --release -p rom-core --no-default-features --quiet -- -D warnings; \
	else echo "lint: clippy is not installed; skipped"; fi
	@$(PYTHON3) .ci/msrv.py

# rom-core's tests in the same feature resolution as the extension (rom-py selected too,
# the benchmarks' criterion left out), so that they reuse its release build. `--tests`
# builds the test targets only: the examples that are not tests are compiled by clippy's
# `--all-targets` check in `lint` and need no release build here.
test-rust: $(TOOLS)
	cargo test --release --workspace --exclude rom-bench --tests
	cargo test --release --workspace --exclude rom-bench --doc

# PYTEST_WORKERS worker processes (2 unless set), each test file on one of them (module
# fixtures are computed once).
PYTEST_WORKERS ?= 2
test-python: build
	$(PY) -m pytest -q -n $(PYTEST_WORKERS) --dist loadfile

test: build lint test-rust test-python

paper: build
	$(PY) -m lcorom paper --out $(OUT)

bench: build
	cargo bench
	$(PY) benches/python_vs_scipy.py
	$(PY) benches/dense_output.py

clean:
	rm -rf $(VENV) target
