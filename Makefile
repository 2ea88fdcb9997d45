# Everything a fresh machine with only python3 and make needs.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# Two test workers more than the cores: much of the suite waits on the wall clock (SITL vehicles, agent and
# console processes), and the extra workers compute while the others wait (tests/conftest.py spreads those files
# out). On two cores, --dist loadfile: 3 workers 172 s, 4 workers 150 s, 5 workers 153 s; --dist worksteal (an
# idle worker takes tests from a busy one's queue, so no long file trails on one worker), 4 workers: 133 s.
TEST_WORKERS ?= $(shell python3 -c "import os; print(len(os.sched_getaffinity(0)) + 2)")

.PHONY: demo test lint bench install clean

$(STAMP): pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/flysafe run examples/sim-search.yaml --fast

# Each module is compiled once, not again in every test worker and every process a test starts: Python's
# bytecode cache (__pycache__/, ignored by git) is on for the tests even where PYTHONDONTWRITEBYTECODE is set.
test: $(STAMP)
	env -u PYTHONDONTWRITEBYTECODE $(PY) -m pytest -q -n $(TEST_WORKERS) --dist worksteal

lint: $(STAMP)
	$(VENV)/bin/ruff check gcs drivers sim mocap tests bench examples
	$(VENV)/bin/ruff format --check gcs drivers sim mocap tests bench examples
	$(VENV)/bin/mypy

bench: $(STAMP)
	for b in bench/bench_*.py; do $(PY) $$b || exit 1; done

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache
