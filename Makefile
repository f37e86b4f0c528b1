# The commands the README names. Every target installs what it needs first.
SHELL := /bin/bash
.SHELLFLAGS := -eu -o pipefail -c
.DEFAULT_GOAL := help

# The first Python >= 3.11.5 found (the pinned versions in constraints.txt need it).
PYTHON_CANDIDATES := python3.11 python3.12 python3.13 python3 $(HOME)/.pyenv/shims/python3.11
ifeq ($(origin PYTHON), undefined)
PYTHON := $(shell for p in $(PYTHON_CANDIDATES); do \
	command -v $$p > /dev/null 2>&1 && $$p -c 'import sys; sys.exit(sys.version_info < (3, 11, 5))' 2> /dev/null \
	&& { command -v $$p; break; }; done)
endif
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
LAB_STAMP := $(VENV)/.installed-lab
BUILD := _build
JB_FLAGS := -W -n --keep-going
# The notebooks the book executes, and how their volatile metadata (per-cell execution timestamps)
# is stripped: outputs, execution counts and cell ids stay, as nbval and the book need them.
NOTEBOOKS := $(wildcard chapters/*.ipynb chapters/exercises/*.ipynb)
STRIP := $(BIN)/nbstripout --keep-output --keep-count --keep-id
# The repository the book lives in is set in one place, `repository` in _config.yml: the launch
# buttons read it there, and `make colab` writes it into the notebooks' first (Colab) cell.
REPOSITORY_URL := $(shell sed -n '/^repository:/,/^[^ ]/s/^  url: *//p' _config.yml)
REPOSITORY_BRANCH := $(shell sed -n '/^repository:/,/^[^ ]/s/^  branch: *//p' _config.yml)
# make test prints the 25 slowest tests and the seconds of each group (tests/conftest.py), and
# keeps that report in $(BUILD)/test-times.txt; TEST_FLAGS passes more pytest options.
# TEST_WORKERS is how many pytest-xdist workers share the tests (tests/conftest.py groups them):
# one per core; one more made the suite 4 % faster on 2 cores but starved the grader's time limits.
TEST_WORKERS ?= $(shell nproc)
TEST_FLAGS ?=
# The fast inner loop: every test but the slow groups that tests/conftest.py marks.
UNIT_MARKS := not (book or browser or grader or notebooks or lab or bench)
# JupyterLab refuses to start as root without --allow-root (a container, WSL, a cloud VM).
LAB_ROOT := $(if $(filter 0,$(shell id -u)),--allow-root)
LAB_FLAGS ?=
# axe-core (the accessibility engine of the browser test), from the npm registry, pinned.
AXE_VERSION := 4.14.1
AXE := $(BUILD)/vendor/axe-core-$(AXE_VERSION)/node_modules/axe-core/axe.min.js
# MathJax 4 and its default font, from the npm registry, pinned; _ext/mathjax_local.py serves
# them from the book (it reads this version from here).
MATHJAX_VERSION := 4.1.3
MATHJAX := $(BUILD)/vendor/mathjax-$(MATHJAX_VERSION)/node_modules/mathjax/tex-chtml.js

help:
	@echo "make book     build the HTML book (student edition; EDITION=instructor for solutions) into $(BUILD)/html"
	@echo "make unit     run the lib unit tests alone (well under a minute)"
	@echo "make test     lint, then unit tests, notebook tests (nbval), the strict book build, the browser and lab tests"
	@echo "make pdf      print the built book, in table-of-contents order, to $(BUILD)/book.pdf"
	@echo "make lab      start JupyterLab on chapters/"
	@echo "make student  write the student version of the exercises to $(BUILD)/student"
	@echo "make grade    grade SUBMISSIONS=... into $(BUILD)/grades"
	@echo "make bench    measure performance into $(BUILD)/bench"
	@echo "make lint     ruff (check, and format on the notebooks) over lib, tests, benchmarks, tools and the notebooks; no volatile notebook metadata"
	@echo "make strip    strip volatile metadata (execution timestamps) from the notebooks, keeping outputs"
	@echo "make execute  re-execute notebooks in place as they are committed (NOTEBOOKS=... for some)"
	@echo "make colab    write the first cell (installs the package on Colab only) for the configured repository"

$(STAMP): pyproject.toml constraints.txt
	@test -n "$(PYTHON)" || { echo "make: no Python >= 3.11.5 found (tried $(PYTHON_CANDIDATES)); set PYTHON=..."; exit 1; }
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[book,test]'
	$(BIN)/python -m ipykernel install --sys-prefix --name python3 --display-name "Python 3 (book)" > /dev/null
	touch $@

install: $(STAMP)

system-packages:
	@bash .ci/install-system-packages

$(AXE): | system-packages
	npm install --silent --no-save --no-audit --no-fund --prefix $(BUILD)/vendor/axe-core-$(AXE_VERSION) axe-core@$(AXE_VERSION)

$(MATHJAX):
	@bash .ci/install-system-packages npm
	npm install --silent --no-save --no-audit --no-fund --prefix $(BUILD)/vendor/mathjax-$(MATHJAX_VERSION) \
		mathjax@$(MATHJAX_VERSION) @mathjax/mathjax-newcm-font@$(MATHJAX_VERSION)

$(LAB_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[lab]'
	touch $@

# The edition `make book` builds: student (exercise pages without solutions, the default) or
# instructor (solutions folded behind a toggle): make book EDITION=instructor.
EDITION ?= student

# Build into a staging folder and move it into place only when the whole build succeeded,
# so a failed build never leaves a half-written book behind that looks whole.
book: $(STAMP) $(MATHJAX)
	@case "$(EDITION)" in student|instructor) ;; \
	  *) echo "make book: EDITION must be student or instructor, not '$(EDITION)'"; exit 2;; esac; \
	start=$$(date +%s); \
	rm -rf $(BUILD)/staging; \
	src=.; \
	if [ "$(EDITION)" = student ]; then \
	  src=$(BUILD)/editions/student; $(BIN)/python -m lib.grading edition --out $$src > /dev/null; fi; \
	$(BIN)/python tests/book_cache.py --execute $$src; \
	$(BIN)/jupyter-book build $$src --path-output $(BUILD)/staging $(JB_FLAGS); \
	rm -rf $(BUILD)/html; \
	mv $(BUILD)/staging/_build/html $(BUILD)/html; \
	rm -rf $(BUILD)/staging; \
	echo "Built the $(EDITION) edition in $$(( $$(date +%s) - start )) s. Open $(CURDIR)/$(BUILD)/html/index.html"

unit: $(STAMP)
	$(BIN)/python -m pytest tests -m "$(UNIT_MARKS)" -p no:cacheprovider -q

test: $(STAMP) $(LAB_STAMP) lint system-packages $(AXE) $(MATHJAX)
	AXE_CORE_JS=$(AXE) $(BIN)/python -m pytest tests chapters --nbval --nbval-sanitize-with tests/nbval_sanitize.cfg \
		--nbval-current-env -p no:cacheprovider --durations=25 -n $(TEST_WORKERS) --dist loadgroup --no-loadscope-reorder $(TEST_FLAGS)

# Re-pin every dependency from pyproject.toml into constraints.txt (after changing a dependency).
constraints:
	rm -rf $(BUILD)/pin-venv
	$(PYTHON) -m venv $(BUILD)/pin-venv
	$(BUILD)/pin-venv/bin/python -m pip install --quiet --upgrade pip
	$(BUILD)/pin-venv/bin/python -m pip install --quiet '.[book,test,lab]'
	{ sed -n '1,2p' constraints.txt; $(BUILD)/pin-venv/bin/python -m pip freeze --exclude-editable \
		| grep -v '^socrl-book'; } > constraints.new && mv constraints.new constraints.txt
	rm -rf $(BUILD)/pin-venv

# Chromium prints every page of the built book with page headers and numbers; pypdf puts the
# contents in front and adds bookmarks (tests/book_pdf.py; needs chromium, chromium-driver).
pdf: book system-packages
	$(BIN)/python tests/book_pdf.py $(BUILD)/html $(BUILD)/book.pdf

lint: $(STAMP)
	$(BIN)/ruff check lib tests benchmarks tools chapters
	$(BIN)/ruff format --check chapters
	@$(STRIP) --verify $(NOTEBOOKS) || { echo "make: notebooks carry volatile metadata; run make strip"; exit 1; }

strip: $(STAMP)
	$(STRIP) $(NOTEBOOKS)

execute: $(STAMP)
	$(BIN)/python tools/execute.py $(NOTEBOOKS)

colab: $(STAMP)
	$(BIN)/python tools/colab.py "$(REPOSITORY_URL)" "$(REPOSITORY_BRANCH)" $(NOTEBOOKS)

lab: $(LAB_STAMP)
	$(BIN)/jupyter lab --notebook-dir=chapters $(LAB_ROOT) $(LAB_FLAGS)

.PHONY: help install book unit test pdf lint strip execute colab lab constraints system-packages

# The exercises: student version, grading a folder, Gradescope bundles (chapters/exercises/README.md).
SUBMISSIONS ?= submissions
GRADE_FLAGS ?= --workers 2
student: $(STAMP)
	$(BIN)/python -m lib.grading student --out $(BUILD)/student
	$(BIN)/python -m lib.grading student --out editions/student

grade: $(STAMP)
	$(BIN)/python -m lib.grading grade $(SUBMISSIONS) --out $(BUILD)/grades $(GRADE_FLAGS)

gradescope: $(STAMP)
	$(BIN)/python -m lib.grading gradescope --out $(BUILD)/gradescope

.PHONY: student grade gradescope

# Side-by-side measurements (benchmarks/README.md); BENCH_FLAGS=--quick for a smoke run.
BENCH_FLAGS ?=
bench: $(STAMP) $(MATHJAX) system-packages
	$(BIN)/python benchmarks/run.py --out $(BUILD)/bench $(BENCH_FLAGS)

.PHONY: bench
