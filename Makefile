.PHONY: install develop test lint stub stubtest fmt bench clean

PYTHON ?= python3

# Build the extension (release) and install the package with the test tools.
install:
	$(PYTHON) -m pip install ".[test,dask]"

# Build the extension in release mode into the source tree (python/drillopt/_core*.so).
develop:
	maturin develop --release

test:
	cargo test --release --workspace
	$(PYTHON) -m pytest -q

lint: stubtest
	cargo fmt --all -- --check
	cargo clippy --workspace --all-targets -- -D warnings
	ruff check python tests scripts
	ruff format --check python tests scripts

# Write python/drillopt/_core.pyi from the compiled module (needs the extension built).
stub:
	$(PYTHON) scripts/gen_stub.py

# The stub is what the compiled module gives, and matches it (mypy's stubtest).
stubtest:
	$(PYTHON) scripts/gen_stub.py --check
	$(PYTHON) -m mypy.stubtest drillopt._core

fmt:
	cargo fmt --all
	ruff format python tests scripts
	ruff check --fix python tests scripts

bench:
	cargo bench -p drill-core
	$(PYTHON) benches/study.py study --quiet

clean:
	cargo clean
	rm -rf build dist .pytest_cache .ruff_cache drillopt-out
	find python tests -name __pycache__ -type d -prune -exec rm -rf {} +
	rm -f python/drillopt/_core*.so python/drillopt/_core*.pyd
