#!/usr/bin/env bash
# Build our SCR robot for stock TORCS 1.3.7 into a private folder; the system install stays untouched.
#   torcs/build.sh [BUILD_DIR]   (default build/torcs)
# Steps: system packages (apt, when root) -> TORCS headers from Debian's source package -> compile the
# robot and the GUI start-up library (camera mode) -> a private libdir that symlinks the system's lib/,
# modules/ and drivers/* and adds ours. Camera mode also needs Xvfb and Mesa's software OpenGL.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BUILD="$(realpath -m "${1:-$ROOT/build/torcs}")"
SYSLIB="${TORCS_SYSTEM_LIBDIR:-/usr/lib/x86_64-linux-gnu/torcs}"
PACKAGES="torcs torcs-data libplib-dev g++ xvfb libgl1-mesa-dri libgl-dev"
ROBOT=tl_scr

die() { echo "error: $*" >&2; exit 1; }

install_packages() {
  local missing=""
  for p in $PACKAGES; do dpkg -s "$p" >/dev/null 2>&1 || missing="$missing $p"; done
  [ -z "$missing" ] && return
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    echo ">> apt-get install$missing"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $missing >/dev/null
  else
    die "missing packages:$missing; run 'sudo apt-get install$missing' (or 'sudo make torcs')"
  fi
}

# The Debian mirror, suite and key the machine already uses, as a deb-src entry of our own.
apt_source_entry() {
  local uri="" suite="" key="" components="main"
  local stanza
  stanza=$(awk -v RS= '/URIs:/ && !/security/ {print; exit}' /etc/apt/sources.list.d/*.sources 2>/dev/null || true)
  if [ -n "$stanza" ]; then
    uri=$(awk '/^URIs:/ {print $2; exit}' <<<"$stanza")
    suite=$(awk '/^Suites:/ {print $2; exit}' <<<"$stanza")
    key=$(awk '/^Signed-By:/ {print $2; exit}' <<<"$stanza")
    components=$(awk '/^Components:/ {$1 = ""; print substr($0, 2); exit}' <<<"$stanza")
  else
    read -r uri suite components < <(grep -hsE '^deb +(\[[^]]*\] +)?[a-z]+:' /etc/apt/sources.list \
      /etc/apt/sources.list.d/*.list | grep -v security | sed -E 's/\[[^]]*\] +//' | head -1 | cut -d' ' -f2-)
  fi
  [ -n "$uri" ] && [ -n "$suite" ] || die "no Debian apt source found; add one to /etc/apt/sources.list"
  printf 'Types: deb-src\nURIs: %s\nSuites: %s\nComponents: %s\n' "$uri" "$suite" "${components:-main}"
  [ -n "$key" ] && printf 'Signed-By: %s\n' "$key"
  return 0
}

# TORCS ships no -dev package: take the few headers we compile against from the source package.
fetch_headers() {
  local inc="$BUILD/include"
  [ -f "$inc/.complete" ] && return
  local apt="$BUILD/apt" src="$BUILD/src"
  mkdir -p "$apt/sources.list.d" "$apt/lists/partial" "$apt/cache/archives/partial" "$src"
  apt_source_entry > "$apt/sources.list.d/torcs-src.sources"
  local opts=(-o Dir::Etc::SourceParts="$apt/sources.list.d" -o Dir::Etc::SourceList=/dev/null
              -o Dir::State::Lists="$apt/lists" -o Dir::Cache="$apt/cache" -o APT::Sandbox::User=root)
  echo ">> fetching the TORCS source package (headers only are kept) into $src"
  apt-get "${opts[@]}" update -qq || die "apt-get update of the private deb-src entry failed (network?)"
  (cd "$src" && apt-get "${opts[@]}" source --download-only -qq torcs) \
    || die "'apt-get source --download-only torcs' failed; check network access to the Debian mirror"
  local orig
  orig=$(ls "$src"/torcs_*.orig.tar.* | head -1)
  rm -rf "$inc.tmp" && mkdir -p "$inc.tmp"
  tar -xf "$orig" -C "$inc.tmp" --strip-components=1 --wildcards \
    '*/src/interfaces/*.h' '*/src/libs/tgf/*.h' '*/src/libs/robottools/*.h' '*/src/linux/osspec.h' \
    '*/src/libs/math/*.h'
  mkdir -p "$inc.tmp/flat/tmath"
  cp "$inc.tmp"/src/interfaces/*.h "$inc.tmp"/src/libs/tgf/*.h "$inc.tmp"/src/libs/robottools/*.h \
     "$inc.tmp"/src/linux/osspec.h "$inc.tmp/flat/"
  cp "$inc.tmp"/src/libs/math/*.h "$inc.tmp/flat/tmath/"
  rm -rf "$inc" && mv "$inc.tmp/flat" "$inc" && rm -rf "$inc.tmp"
  rm -f "$src"/torcs_*.orig.tar.*   # 394 MB we no longer need
  touch "$inc/.complete"
}

build_robot() {
  local lib="$BUILD/lib"
  mkdir -p "$lib/drivers/$ROBOT"
  [ -d "$SYSLIB/lib" ] || die "TORCS libraries not found in $SYSLIB; run 'sudo apt-get install torcs'"
  echo ">> compiling $ROBOT.so"
  g++ -O2 -std=c++17 -fPIC -shared -Wall -I"$BUILD/include" \
    "$ROOT/torcs/src/$ROBOT.cpp" -o "$lib/drivers/$ROBOT/$ROBOT.so" \
    -L"$SYSLIB/lib" -lrobottools -ltgf -lGL -ldl -Wl,-rpath,"$SYSLIB/lib"
  echo ">> compiling tl_gui.so (starts a race in GUI mode without menus, for the camera)"
  g++ -O2 -std=c++17 -fPIC -shared -Wall -I"$BUILD/include" "$ROOT/torcs/src/tl_gui.cpp" -o "$lib/tl_gui.so" \
    -L"$SYSLIB/lib" -lraceengine -ltgfclient -ltgf -lplibssg -lglut -Wl,-rpath,"$SYSLIB/lib"
  cp "$ROOT/torcs/$ROBOT.xml" "$lib/drivers/$ROBOT/$ROBOT.xml"
  ln -sfn "$SYSLIB/lib" "$lib/lib"
  ln -sfn "$SYSLIB/modules" "$lib/modules"
  for d in "$SYSLIB"/drivers/*; do ln -sfn "$d" "$lib/drivers/$(basename "$d")"; done
  echo ">> TORCS robot ready: $lib/drivers/$ROBOT/$ROBOT.so"
}

install_packages
fetch_headers
build_robot
