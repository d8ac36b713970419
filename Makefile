# Targets mirror CI: `.ci/run` is `make test`.
# Works without a virtualenv (root pip) as well as inside one.

PYTHON ?= python3
PIP ?= $(PYTHON) -m pip
# The Rust crates that run as plain `cargo test` (the PyO3 extension cannot link a test binary).
CARGO_TEST ?= cargo test --workspace --exclude lmstar-py

.PHONY: help install test test-rust test-python demo lint bench clean

help:
	@echo "make install      build the extension and install lmstar with its test, train and ray extras (pip)"
	@echo "make test         install, then the Rust tests and the pytest suite (what CI runs)"
	@echo "make test-rust    only the Rust tests"
	@echo "make test-python  only pytest (against the installed package)"
	@echo "make demo         install, then 'lmstar demo'"
	@echo "make lint         clippy (warnings are errors) and mypy.stubtest of lmstar._lmstar"
	@echo "make bench        criterion benchmarks of lmstar-core"

install:
	$(PIP) install --quiet --disable-pip-version-check ".[test,train,ray]"

test: install test-rust test-python

test-rust:
	$(CARGO_TEST)

# pytest exits 5 when it collected no tests; make treats that as a failure like any non-zero.
test-python:
	$(PYTHON) -m pytest tests

demo: install
	lmstar demo

lint: install
	cargo clippy --workspace --all-targets -- -D warnings
	cd /tmp && $(PYTHON) -m mypy.stubtest lmstar._lmstar
	$(PYTHON) -m mypy python/lmstar

bench:
	cargo bench -p lmstar-core

clean:
	cargo clean
	rm -rf dist build .pytest_cache python/lmstar/*.so
