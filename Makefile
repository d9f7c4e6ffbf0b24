# Two entry points that work on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
# The demo needs only the fast ray caster; the suite also exercises CAD import and Dask. Each
# stamp records one install, so a fresh `make demo` does not wait for OpenCascade and Dask.
DEMO_STAMP := $(VENV)/.installed-demo
STAMP := $(VENV)/.installed
EXTRAS := test,embree,cad,dask

.PHONY: demo test lint bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# compileall: an editable install leaves the project's own modules uncompiled, and where
# PYTHONDONTWRITEBYTECODE is set every command compiles them again (0.03-0.07 s a start, measured).
$(DEMO_STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet -e ".[embree]"
	$(BIN)/python -m compileall -q twin plugins
	touch $(DEMO_STAMP)

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet -e ".[$(EXTRAS)]"
	$(BIN)/python -m compileall -q twin plugins
	touch $(STAMP) $(DEMO_STAMP)

# Exit 1 means the demo ran and some rows are not ok (the table says why): still a finished demo.
# A crash exits 3 and bad input 2: those fail.
demo: $(DEMO_STAMP)
	$(BIN)/twin demo --out out/demo || test $$? -eq 1

# The report.html test renders the page in Debian's headless chromium: installed here if missing.
test: $(STAMP)
	bash scripts/ensure-chromium
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -n 2

lint: $(STAMP)
	$(BIN)/ruff check .

bench: $(STAMP)
	$(BIN)/python -m bench

clean:
	rm -rf $(VENV) out build *.egg-info
