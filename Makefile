# The two commands of the README. Each one makes its own virtual environment.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
OUT    ?= out/demo

.PHONY: demo test bench pictures clean

$(BIN)/.installed: pyproject.toml
	@$(PYTHON) -c 'import sys; sys.exit(sys.version_info < (3, 11))' || { echo "hierusd needs Python 3.11 or newer: make PYTHON=python3.11 ..." >&2; exit 1; }
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	@# byte-code now, as pip does for a regular install: an editable one is compiled on every
	@# start where PYTHONDONTWRITEBYTECODE is set (~20 ms of each command and worker start)
	$(BIN)/python -m compileall -q hierusd cli > /dev/null
	touch $@

demo: $(BIN)/.installed
	$(BIN)/python samples/demo.py --out $(OUT)

test: $(BIN)/.installed
	$(BIN)/python -m pytest -q

pictures: $(BIN)/.installed
	$(BIN)/python samples/readme_pictures.py

bench: $(BIN)/.installed
	$(BIN)/python -m pip install --quiet -e ".[test,bench]"
	$(BIN)/python benchmarks/run_all.py

clean:
	rm -rf $(VENV) out
