# hairstudio: `make demo` runs the bundled sample, `make test` the whole test suite.
# Both install what is missing first (Debian libraries, the virtual environment, the package).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
# Blender (bpy) in its own environment: it pins numpy < 2 (see tools/blender-requirements.txt).
BLENDER_VENV := .venv-blender
DEMO_OUT ?= out/demo

.PHONY: demo test bench system-deps install clean

system-deps:
	@sh tools/system-deps.sh

$(BIN)/activate:
	$(PYTHON) -m venv $(VENV)

$(VENV)/.installed: $(BIN)/activate setup.cfg pyproject.toml
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	touch $@

$(BLENDER_VENV)/.installed: tools/blender-requirements.txt
	$(PYTHON) -m venv $(BLENDER_VENV)
	$(BLENDER_VENV)/bin/pip install --quiet -r tools/blender-requirements.txt
	touch $@

install: system-deps $(VENV)/.installed

# The window on the bundled sample when there is a display, else the headless reconstruction.
demo: install
	@if [ -n "$$DISPLAY$$WAYLAND_DISPLAY" ]; then \
		$(BIN)/hairstudio demo; \
	else \
		echo "no display: the headless demo into $(DEMO_OUT)"; \
		$(BIN)/hairstudio demo --headless $(DEMO_OUT); \
	fi

# The tests also import a result into a real Blender (bpy, ~800 MB, Python 3.11 only).
test: install $(BLENDER_VENV)/.installed
	$(BIN)/python -m pytest -q

bench: install
	$(BIN)/hairstudio bench

clean:
	rm -rf $(VENV) $(BLENDER_VENV) out build *.egg-info
