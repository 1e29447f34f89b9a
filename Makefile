# The two commands of the README's quick start:
#   make book   create the environment (.venv) and build the book into _build/html
#   make test   create the environment if needed and run every check and test
PYTHON ?= python3.11
VENV   := .venv
STAMP  := $(VENV)/.installed
# Jupyter kernels and nbgrader's alembic are found on PATH: run everything from the venv.
export PATH := $(CURDIR)/$(VENV)/bin:$(PATH)
export MPLBACKEND := Agg
export PYDEVD_DISABLE_FILE_VALIDATION := 1

.PHONY: env book test test-fast lint clean

# `make test-fast`: the library's and the assignments' tests (CONTRIBUTING.md), without the
# book, the browser, JupyterLab, the student installs, the grader's class runs and the
# tests marked slow (the assignments' nbgrader runs of right, blank and wrong notebooks).
SLOW_TESTS := tests/test_book.py tests/test_browser.py tests/test_chapter_notebooks.py \
	tests/test_jupyterlab.py tests/test_student_install.py $(wildcard tests/test_course*.py)
FAST_TESTS := $(filter-out $(SLOW_TESTS),$(wildcard tests/test_*.py))

env: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/python -m pip install --quiet --upgrade "pip==25.3"
	$(VENV)/bin/python -m pip install --quiet -e ".[dev]"
	$(VENV)/bin/python -m ipykernel install --sys-prefix --name python3 --display-name "Python 3 (robotsense)"
	touch $(STAMP)

book: $(STAMP)
	$(VENV)/bin/jupyter-book build . --warningiserror --nitpick --keep-going
	@echo "Open _build/html/index.html in a browser."

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/mypy lib/robotsense

# Two pytest-xdist workers, one per core; tests/conftest.py groups the tests that share a
# fixture and orders them (the book build first). More workers overload the graders' 20 s
# cell limits on a 2-core machine.
WORKERS ?= 2
XDIST   := -n $(WORKERS) --dist loadgroup --no-loadscope-reorder

test: $(STAMP) lint
	$(VENV)/bin/python -m pytest $(XDIST) --durations=25

test-fast: $(STAMP)
	$(VENV)/bin/python -m pytest $(XDIST) -m "not slow" $(FAST_TESTS)

clean:
	rm -rf _build .pytest_cache
