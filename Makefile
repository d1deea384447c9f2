# The two commands of the quick start are `make demo` and `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install demo test bench clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[dev]'
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/fleet demo --config deploy/local.toml

# what the tests need from the machine (apt, as root) while the venv installs; then the pure unit
# tests on both cores; then the layers that start processes and time them, alone
# (PYTEST_ARGS=... runs just what it names, in one process)
test:
	@$(PY) -m tests.deps > .deps.log 2>&1 & deps=$$!; \
	  $(MAKE) --no-print-directory install; built=$$?; \
	  wait $$deps; found=$$?; cat .deps.log; rm -f .deps.log; \
	  test $$built -eq 0 && test $$found -eq 0
ifdef PYTEST_ARGS
	$(BIN)/python -m pytest $(PYTEST_ARGS)
else
	$(BIN)/python -m pytest -n 2 tests/unit
	$(BIN)/python -m pytest --durations=25 tests/integration tests/system tests/faults
endif

bench: $(STAMP)
	@for b in bench/*.py; do echo "== $$b"; $(BIN)/python $$b || exit 1; done

clean:
	rm -rf $(VENV) build *.egg-info
