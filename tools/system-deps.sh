#!/usr/bin/env bash
# The Debian packages the tests need, installed when missing where that is possible (root and
# apt-get); otherwise one line names what is missing and which tests will skip (pytest prints
# each skip's reason at the end of the run). Never fails: a missing package only skips tests.
set -uo pipefail

declare -A why=(
  [libosmesa6]="the MuJoCo video tests (rtr simulate --video): MuJoCo renders offscreen with OSMesa"
  [chromium]="the viewer's browser tests (headless Chromium loads the page)"
  [gcc-avr]="the firmware tests (make firmware: the AVR compiler)"
  [avr-libc]="the firmware tests (make firmware: the AVR C library)"
  [simavr]="the firmware tests (the simulated ATmega2560)"
  [libsimavr-dev]="the firmware tests (the simavr harness is built against libsimavr)"
)
need=()
ldconfig -p 2>/dev/null | grep -q 'libOSMesa\.so' || need+=(libosmesa6)
command -v chromium >/dev/null 2>&1 || need+=(chromium)
command -v avr-gcc >/dev/null 2>&1 || need+=(gcc-avr)
[ -f /usr/lib/avr/include/avr/io.h ] || need+=(avr-libc)
command -v simavr >/dev/null 2>&1 || need+=(simavr)
[ -f /usr/include/simavr/sim_avr.h ] || need+=(libsimavr-dev)
[ ${#need[@]} -eq 0 ] && exit 0

if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
  echo "system-deps: installing ${need[*]} from Debian (apt-get)"
  if apt-get update -qq >/dev/null 2>&1 &&
     DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need[@]}" >/dev/null 2>&1; then
    exit 0
  fi
  echo "system-deps: apt-get could not install ${need[*]}" >&2
fi
for pkg in "${need[@]}"; do
  echo "system-deps: $pkg is missing (Debian: apt-get install $pkg); skipping ${why[$pkg]}" >&2
done
exit 0
