# scenemotion's task runner. `make run` and `make test` install whatever is missing first
# (Debian packages, a venv in .venv, torch, the project, Anny's cache in .cache/anny); a second
# run finds everything in place and starts in seconds.

SHELL := /bin/bash
VENV := .venv
PY := $(VENV)/bin/python
INSTALLED := $(VENV)/.installed
ANNY_CACHE := .cache/anny/.built
VALIDATOR := tools/gltf-validator/node_modules/.package-lock.json
# GL through Mesa (EGL offscreen, Xvfb for the window), libusb for open3d.
DEBS := libgl1 libegl1 libgl1-mesa-dri libegl-mesa0 libglx-mesa0 libusb-1.0-0 xvfb xauth
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
export OMP_WAIT_POLICY := PASSIVE

.PHONY: run test bench setup system-packages

# The studio on the default scene when there is a display; without one, synthesise there into out/synth/.
run: setup
	@if [ -n "$$DISPLAY$$WAYLAND_DISPLAY" ]; then $(VENV)/bin/scenemotion studio --actions sit,stand,walk,lie; \
	else $(VENV)/bin/scenemotion synth --actions sit,stand,walk,lie --samples 2 --out out/synth; fi

test: setup
	$(PY) -m pytest -q

bench: setup
	$(VENV)/bin/scenemotion bench

setup: system-packages $(INSTALLED) $(ANNY_CACHE) $(VALIDATOR)

system-packages:
	@missing=$$(for p in $(DEBS); do dpkg-query -W -f='$${Status}\n' $$p 2>/dev/null | grep -q "ok installed" || echo $$p; done); \
	if [ -n "$$missing" ]; then \
		echo "Installing Debian packages:" $$missing; \
		$(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq $$missing >/dev/null; \
	fi

# torch first, pinned to the CPU build that lies on these machines; the project's range accepts it.
$(INSTALLED): pyproject.toml
	@[ -x $(PY) ] || python3 -m venv $(VENV)
	$(PY) -m pip install -q --disable-pip-version-check torch==2.13.0
	$(PY) -m pip install -q --disable-pip-version-check -e ".[test]"
	@touch $@

$(ANNY_CACHE): $(INSTALLED)
	$(PY) -m core.body.anny_cache
	@touch $@

# The Khronos glTF validator, for tests/core/test_export.py (which skips without it).
$(VALIDATOR): tools/gltf-validator/package-lock.json
	@if command -v npm >/dev/null; then npm ci --prefix tools/gltf-validator --no-audit --no-fund --loglevel=error; \
	else echo "npm not found: the glTF validator test will be skipped"; fi
