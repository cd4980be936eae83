#!/bin/sh
# Debian's headless Chromium for the live view's browser test; best effort, never fails the
# build (the test skips with the reason when no browser is installed).
set -u
if command -v chromium >/dev/null 2>&1; then exit 0; fi
if [ "$(id -u)" != 0 ] || ! command -v apt-get >/dev/null 2>&1; then
    echo "browser: skipped: chromium not installed and cannot apt-get as root"; exit 0
fi
echo "browser: installing chromium"
DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends chromium >/dev/null 2>&1 || {
    apt-get update -q >/dev/null 2>&1
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends chromium >/dev/null ||
        echo "browser: skipped: apt-get install chromium failed"
}
exit 0
