# The two commands of the README: `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# the quick verify's report, keyed by its inputs' hash: the book's verification page reads it
VERIFY_REPORT := build/verify-quick.json

.PHONY: demo test check unit book browser browser-deps bench regenerate clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $@

## demo: set up, simulate the default scenario, write demo.png
demo: $(STAMP)
	$(BIN)/interception simulate --plot demo.png

## test: generated code up to date, the test suite, the book built, the book in a browser
test: check unit book browser

check: $(STAMP)
	$(BIN)/interception regenerate --check
	$(BIN)/interception verify --save $(VERIFY_REPORT)

unit: $(STAMP)
	$(BIN)/python -m pytest -m "not browser" -n auto

## book: every page executed afresh; any cell error or Sphinx warning fails the build
book: $(STAMP)
	rm -rf book/_build
	$(BIN)/jupyter-book build --all -W -n --keep-going book/

## browser: the built book in headless Chromium (skipped without it, except under CI)
browser: $(STAMP)
	$(BIN)/python -m pytest -m browser tests/test_book_browser.py

## browser-deps: Debian's Chromium and ChromeDriver for the browser test (needs root)
browser-deps:
	@if command -v chromium >/dev/null && command -v chromedriver >/dev/null; then \
	  echo "chromium and chromedriver present"; \
	else \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver; \
	fi

regenerate: $(STAMP)
	$(BIN)/interception regenerate

bench: $(STAMP)
	$(BIN)/python bench/run.py

clean:
	rm -rf book/_build build/verify-quick.json .pytest_cache .hypothesis
