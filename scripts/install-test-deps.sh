#!/usr/bin/env bash
# The system packages that tests run for real: docker.io (the image is built and run),
# debootstrap (the hermetic build's base image), nginx (the edge cache in front of a fleet),
# chromium (the page tests: Playwright launches Debian's build; its own browser download is not
# used), curl (the documentation's examples, tests/test_docs.py), redis-server (the tests'
# private Redis servers) and postgresql (the tests' database). Installs only what is missing;
# without root or apt it says what is missing and leaves it to the tests, where a missing
# component fails the test that needs it.
set -euo pipefail

packages=(docker.io debootstrap nginx chromium curl redis-server postgresql)
missing=()
for package in "${packages[@]}"; do
    if ! dpkg-query --show --showformat='${Status}' "$package" 2>/dev/null \
        | grep --quiet "install ok installed"; then
        missing+=("$package")
    fi
done
if [ "${#missing[@]}" -eq 0 ]; then
    exit 0
fi
if [ "$(id -u)" -ne 0 ] || ! command -v apt-get >/dev/null; then
    echo "install-test-deps: not installed: ${missing[*]} (apt-get install ${missing[*]})" >&2
    exit 0
fi
apt-get update --quiet
DEBIAN_FRONTEND=noninteractive apt-get install --yes --quiet "${missing[@]}"
