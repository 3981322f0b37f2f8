# The README's two commands are `make demo` and `make test`. Both set everything up
# from scratch: a virtualenv in .venv, the Rust extension built by maturin (release),
# and the Python dependencies (the `test` extra brings stable-baselines3 and torch).
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.ddmr-deps
export VIRTUAL_ENV := $(abspath $(VENV))

.PHONY: demo test rust-test py-test build bench paper clean

$(STAMP): pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet "maturin>=1.5,<2"
	touch $(STAMP)

# Builds the extension into the venv (cargo is incremental: fast when nothing changed).
build: $(STAMP)
	$(VENV)/bin/maturin develop --release --extras test --quiet

demo: build
	cargo run --release --example paper
	$(PY) -m ddmr_env.demo --out runs/demo

test: build rust-test py-test

rust-test:
	cargo test --release

py-test: build
	$(PY) -m pytest tests

bench:
	cargo bench --bench episode

clean:
	rm -rf $(VENV) target runs out
