# Two commands on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo check test test-foreign test-browser venv fmus clean constraints

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

# the exact versions the published figures were made with (constraints.txt; `make constraints` refreshes it)
$(STAMP): $(BIN)/python pyproject.toml constraints.txt
	$(BIN)/pip install --quiet -c constraints.txt --upgrade pip
	$(BIN)/pip install --quiet -c constraints.txt -e '.[test]'
	touch $(STAMP)

# refresh constraints.txt: the newest releases pyproject.toml admits, installed into a scratch venv and frozen
constraints:
	rm -rf build/constraints-venv
	$(PYTHON) -m venv build/constraints-venv
	build/constraints-venv/bin/pip install --quiet --upgrade pip
	build/constraints-venv/bin/pip install --quiet '.[test,browser]'
	{ echo "# exact versions of every dependency (make constraints); make installs with pip -c constraints.txt"; \
	  build/constraints-venv/bin/pip freeze --all --exclude bilateral-fmu; } > constraints.txt
	rm -rf build/constraints-venv

venv: $(STAMP)

fmus: $(STAMP)
	$(BIN)/python build_fmu.py --out dist

demo: fmus
	@mkdir -p results
	$(BIN)/bilateral evaluate paper
	$(BIN)/bilateral simulate dist/bilateral.ssp --parameter-set noise-free \
		--output results/noise-free.csv --plot results/noise-free.png
	@# the paper's literal design diverges under its own noise (exit 4 = diverged): say so, fail on anything else
	@$(BIN)/bilateral simulate dist/bilateral.ssp --output results/paper-bilateral.csv; rc=$$?; \
	  if [ $$rc -eq 4 ]; then echo "demo: the paper's literal design diverged under its 0.01 rad noise, as expected (docs/robust-mode.md)"; else exit $$rc; fi
	$(BIN)/bilateral report --out results
	@echo "FMUs and dist/bilateral.ssp in dist/; results (report.md, metrics.json, figures, CSVs) in results/"

# the whole suite on every core (pytest-xdist), one test file per worker: a file's module fixtures
# (its FMUs, libraries, simulations) are built once; conftest builds the session's FMUs once in all and
# hands out the files with a slow test first (in collection order: --no-loadscope-reorder)
TEST_WORKERS ?= auto

test: $(STAMP)
	$(BIN)/python -m pytest -n $(TEST_WORKERS) --dist loadfile --no-loadscope-reorder

# the quick tier (tests/conftest.py --quick): the unit tests and a co-simulation of the test FMUs, no
# FMU build and no slow test -- about a minute; `make test` still runs everything
check: $(STAMP)
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist loadfile --quick

# not in `make test`: the shipped win64 and aarch64-linux binaries of every native FMU and the loop FMU,
# on every parameter set, under wine64 and qemu-user against linux64, bit for bit (tests/foreign_native.py;
# report in build/foreign-report.tsv). Installs the Debian packages it needs when missing (root, apt-get).
FOREIGN_DEBS := wine64 qemu-user libc6-arm64-cross

test-foreign: $(STAMP)
	@if ! { [ -x /usr/lib/wine/wine64 ] && command -v qemu-aarch64 >/dev/null && [ -d /usr/aarch64-linux-gnu/lib ]; }; then \
	  apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends $(FOREIGN_DEBS); fi
	$(BIN)/python -m pytest -q tests/foreign_native.py

# not in `make test`: bilateral check's HTML report in a real browser, headless Chromium and its
# driver from Debian's packages (chromium, chromium-driver), driven by selenium (docs/check.md)
test-browser: $(STAMP)
	command -v chromium >/dev/null && command -v chromedriver >/dev/null || \
	  { apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium chromium-driver; }
	$(BIN)/pip install --quiet -c constraints.txt -e '.[test,browser]'
	$(BIN)/python -m pytest -q tests/browser_report.py

clean:
	rm -rf dist build results .pytest_cache
