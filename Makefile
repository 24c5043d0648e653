# Two commands do all the set-up on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install bytecode test demo bench fuzz clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e ".[dev]"
	touch $(STAMP)

install: $(STAMP) bytecode

# The project's bytecode, written ahead (an editable install writes none, and where
# PYTHONDONTWRITEBYTECODE is set Python never writes it at import): every hertzfix process
# would otherwise compile its ~100 modules again, ~0.25 s of each command's start. Only the
# modules changed since are compiled again.
bytecode: $(STAMP)
	$(BIN)/python -m compileall -q src planners

test: $(STAMP) bytecode
	$(BIN)/ruff check src planners tests benchmarks examples
	$(BIN)/mypy src/hertzfix
	$(BIN)/python -m pytest

demo: $(STAMP) bytecode
	$(BIN)/hertzfix plan examples/parts/l_bracket.stl --contacts 7 --tip-radius 10 --units mm \
		--part-material aluminium-6061 --tip-material bearing-steel --out plan/
	$(BIN)/hertzfix analyze plan/plan.json

bench: $(STAMP) bytecode
	$(BIN)/python benchmarks/report.py --update-readme

fuzz: $(STAMP)
	HERTZFIX_FUZZ_EXAMPLES=$${HERTZFIX_FUZZ_EXAMPLES:-3000} $(BIN)/python -m pytest tests/test_fuzz.py tests/test_fuzz_inputs.py -p no:warnings

clean:
	rm -rf $(VENV) build *.egg-info src/*.egg-info
