# The README's two commands are `make demo` and `make test`; both set up first.
PY := .venv/bin/python
EXAMPLE ?= examples/sphere

.PHONY: setup demo test test-heavy schema bench clean

setup:
	@bash scripts/setup.sh

demo: setup
	$(PY) -m examples.run $(EXAMPLE) --denoise

test: setup
	$(PY) -m pytest -q

test-heavy: setup
	$(PY) -m pytest -q -m heavy

schema: setup
	$(PY) -m usdfire.plugin.generate
	$(PY) scripts/schema_docs.py

bench: setup
	$(PY) -m pip install -q -e ".[bench]" "numpy<2"
	$(PY) -m bench

clean:
	rm -rf out build .pytest_cache
