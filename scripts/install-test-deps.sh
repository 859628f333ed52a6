#!/usr/bin/env bash
# System packages the tests drive, installed where missing (Debian/Ubuntu, as root or with sudo):
# chromium for the page tests (Playwright launches it; its own browser download is not used).
set -euo pipefail
missing=()
command -v chromium >/dev/null 2>&1 || missing+=(chromium)
if [ ${#missing[@]} -gt 0 ]; then
  sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${missing[@]}"
fi
