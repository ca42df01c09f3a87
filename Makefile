# gelgrain: the two commands a newcomer types are `make run` and `make test`.
PYTHON ?= python3
VENV   ?= .venv
PY      = $(VENV)/bin/python
STAMP   = $(VENV)/.installed
TSTAMP  = $(VENV)/.installed-test
SRC     = pyproject.toml
# the tested versions (make lock refreshes them); make test-latest tries the newest instead
LOCK   ?= requirements/lock.txt
PIPC    = $(if $(LOCK),-c $(LOCK))
PIPFLAGS ?=
UV      = uv==0.13.15
KSTAMP  = $(VENV)/.kernels-cache
KERNELS = $(wildcard src/gelgrain/_kernels/*.py) src/gelgrain/_config.py

.PHONY: run experiment test test-latest lock lint bench clean clean-cache install

$(VENV)/bin/python:
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --upgrade pip

$(STAMP): $(VENV)/bin/python $(SRC) $(LOCK)
	$(PY) -m pip install $(PIPFLAGS) $(PIPC) -e .
	touch $@

$(TSTAMP): $(STAMP)
	$(PY) -m pip install $(PIPFLAGS) $(PIPC) -e ".[test]"
	touch $@

install: $(STAMP)

# numba's on-disk cache goes stale when a kernel it inlined from another file changes (it keys
# each kernel by its own file only), so any edit under _kernels/ clears the whole cache before
# the next run (docs/architecture.md, numba pitfalls)
$(KSTAMP): $(KERNELS) | $(VENV)/bin/python
	find src -name '*.nbi' -delete -o -name '*.nbc' -delete
	touch $@

## make run: set up .venv if needed, then run the main job on its default settings
run: $(STAMP) $(KSTAMP)
	$(VENV)/bin/gelgrain reproduce --out results

## make experiment: the paper's laboratory tests on its two-sand mixture, beside the paper's
## numbers (gelgrain experiment; resumable: a re-run skips the finished tasks)
experiment: $(STAMP) $(KSTAMP)
	$(VENV)/bin/gelgrain experiment --out results/experiment

## make test: set up .venv with the test extras, then run the whole test suite
test: $(TSTAMP) $(KSTAMP)
	$(VENV)/bin/ruff check src tests benchmarks
	$(VENV)/bin/lint-imports
	$(PY) -m pytest -q

## make test-latest: the same suite in .venv-latest with the newest releases pip finds (no lock)
test-latest:
	rm -f .venv-latest/.installed .venv-latest/.installed-test
	$(MAKE) test VENV=.venv-latest LOCK= PIPFLAGS="--upgrade --upgrade-strategy eager"

## make lock: re-resolve requirements/lock.txt to the newest releases (then run make test)
lock: $(VENV)/bin/python
	$(PY) -m pip install -q $(UV)
	$(VENV)/bin/uv pip compile pyproject.toml --extra test --universal --python-version 3.11 \
		--upgrade -o $(LOCK)

## make lint: ruff, and the layer contracts of pyproject.toml (import-linter)
lint: $(TSTAMP)
	$(VENV)/bin/ruff check src tests benchmarks
	$(VENV)/bin/lint-imports

bench: $(STAMP)
	$(PY) benchmarks/bench_fire.py

## make clean-cache: drop numba's compiled kernels (numba's cache does not notice that a kernel
## it inlined from another file changed; make run / make test do it after kernel edits)
clean-cache:
	find src -name '*.nbi' -delete -o -name '*.nbc' -delete

clean: clean-cache
	rm -rf $(VENV) .venv-latest results .pytest_cache
