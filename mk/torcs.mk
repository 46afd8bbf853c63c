# Real TORCS backend: our SCR robot for stock TORCS 1.3.7 (see docs/torcs.md).
# `make torcs`: as root apt-installs torcs, torcs-data, libplib-dev, g++ and, for TORCS's own camera
# frames, xvfb, libgl1-mesa-dri (software OpenGL) and libgl-dev; fetches TORCS's headers
# from Debian's source package into build/torcs/include (private apt sources: the system's apt and
# TORCS config stay untouched); compiles torcs/src/tl_scr.cpp into build/torcs/lib/drivers/tl_scr/
# and torcs/src/tl_gui.cpp into build/torcs/lib/tl_gui.so, next to links to the system's TORCS
# modules. Missing pieces stop it with the command that fixes them.
TORCS_BUILD ?= build/torcs
TORCS_ROBOT := $(TORCS_BUILD)/lib/drivers/tl_scr/tl_scr.so
TORCS_GUI := $(TORCS_BUILD)/lib/tl_gui.so

.PHONY: torcs torcs-setup
torcs: $(TORCS_ROBOT) $(TORCS_GUI)

$(TORCS_ROBOT) $(TORCS_GUI) &: torcs/src/tl_scr.cpp torcs/src/tl_gui.cpp torcs/tl_scr.xml torcs/build.sh
	torcs/build.sh $(TORCS_BUILD)

# Part of `make setup`/`make test`: required as root (CI), optional otherwise (the TORCS tests skip).
torcs-setup:
	@if [ "$$(id -u)" = 0 ]; then $(MAKE) --no-print-directory torcs; \
	else $(MAKE) --no-print-directory torcs || echo ">> real TORCS backend not built (see above): its tests skip"; fi

EXTRA_SETUP += torcs-setup
