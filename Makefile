# Quick start: `make demo` runs the simulated harvest, `make test` runs every test.
# Both install what they need: system packages with apt-get (as root) and a venv with pip.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
APT_PACKAGES := gpsd gpsd-clients gcc-avr avr-libc binutils-avr simavr libsimavr-dev libsimavrparts1 libelf-dev pkg-config

.PHONY: venv sysdeps demo test lint bench firmware clean

$(BIN)/wheatnav: pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[all,test]'
	touch $@

venv: $(BIN)/wheatnav

sysdeps:
	@missing=""; for p in $(APT_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  echo "installing system packages:$$missing"; \
	  if [ "$$(id -u)" = 0 ]; then SUDO=; else SUDO=sudo; fi; \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq --no-install-recommends $$missing; \
	fi

demo: venv
	$(BIN)/wheatnav demo --out out/demo

lint: venv
	$(BIN)/ruff check src tests benchmarks

test: sysdeps venv lint
	$(MAKE) -C firmware
	$(BIN)/python -m pytest -q

bench: venv
	$(BIN)/wheatnav bench render
	$(BIN)/wheatnav bench vision

firmware: sysdeps
	$(MAKE) -C firmware

clean:
	rm -rf $(VENV) out .pytest_cache .ruff_cache
	$(MAKE) -C firmware clean
