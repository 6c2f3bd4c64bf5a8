# Quick start: `make demo` (install, build the demo talker's corpus, train, evaluate, serve the study)
# and `make test` (install, then the whole test suite). `make test-quick` skips the slow tests.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
WORK ?= work
FULL ?=
PYTEST_ARGS ?=

.PHONY: install system-deps demo test test-quick serve messages clean

install: $(STAMP)

$(STAMP): pyproject.toml constraints.txt
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	@# the contrib build replaces opencv-python-headless (an environment made before the switch has it; both cannot be installed)
	$(PY) -m pip uninstall --quiet -y opencv-python-headless 2>/dev/null || true
	$(PY) -m pip install --quiet -c constraints.txt -e '.[dev]'
	touch $(STAMP)

# Browser tests need Debian's chromium, the PostgreSQL tests a server binary, the clip-offload test nginx. Installed when
# missing and we may (root with apt-get); otherwise those tests skip with a reason.
system-deps:
	@if { ! command -v chromium >/dev/null || ! ls /usr/lib/postgresql/*/bin/postgres >/dev/null 2>&1 \
	      || ! command -v nginx >/dev/null; } \
	    && [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium postgresql nginx-light >/dev/null; \
	fi

demo: install
	$(PY) -m synthesis demo --work $(WORK) $(if $(FULL),--full,)

test: install system-deps
	$(PY) -m pytest $(PYTEST_ARGS)

test-quick: install
	$(PY) -m pytest -m "not slow and not browser and not postgres" $(PYTEST_ARGS)

serve: install
	$(PY) manage.py serve

# The participant pages' catalogues (evaluation/locale, docs/study.md): `make messages` updates every language's
# .po from the templates and code and compiles the .mo files (committed); `make messages LOCALE=fr` adds French.
MESSAGE_SOURCES := --ignore 'synthesis/*' --ignore 'swdnn/*' --ignore 'tests/*' --ignore 'docs/*' --ignore 'work/*' \
	--ignore '$(VENV)/*' --ignore 'templates/dashboard/*' --ignore 'evaluation/study/dashboard.py'
messages: install
	$(PY) manage.py makemessages --no-obsolete $(if $(LOCALE),-l $(LOCALE),-a) $(MESSAGE_SOURCES)
	cd evaluation && $(abspath $(PY)) ../manage.py compilemessages

clean:
	rm -rf $(VENV) build *.egg-info
