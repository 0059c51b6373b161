#!/bin/sh
# Install Debian's chromium for the headless Meshcat check (tests/test_recording.py).
# Idempotent and never fatal: exits 0 when chromium is present, installed, or cannot be
# installed (the screenshot test then skips and says why).
set -u
CHROMIUM=/usr/bin/chromium
if [ -x "$CHROMIUM" ]; then
    exit 0
fi
if [ "$(id -u)" != "0" ]; then
    echo "install-chromium: $CHROMIUM missing and not root; run 'sudo apt-get install -y chromium'" \
         "to enable the headless recording test (it skips meanwhile)" >&2
    exit 0
fi
if ! command -v apt-get >/dev/null 2>&1; then
    echo "install-chromium: $CHROMIUM missing and no apt-get; the headless recording test skips" >&2
    exit 0
fi
echo "install-chromium: installing Debian's chromium (headless recording test)" >&2
export DEBIAN_FRONTEND=noninteractive
if ! apt-get install -y -q chromium >/dev/null 2>&1; then
    apt-get update -q >/dev/null 2>&1 && apt-get install -y -q chromium >/dev/null 2>&1
fi
if [ -x "$CHROMIUM" ]; then
    echo "install-chromium: $("$CHROMIUM" --version 2>/dev/null)" >&2
else
    echo "install-chromium: could not install chromium (offline?); the headless recording test skips" >&2
fi
exit 0
