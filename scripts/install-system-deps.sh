#!/usr/bin/env bash
# System libraries the Python wheels load at import time but do not ship:
#   libusb-1.0   open3d-cpu's pybind module links against it
#   libgomp1     OpenMP runtime of open3d and opencv
# Installs only what is missing; needs root (or sudo) and Debian/Ubuntu's apt.
set -euo pipefail

missing=()
have_lib() { ldconfig -p 2>/dev/null | grep -q "$1"; }
have_lib 'libusb-1.0.so.0' || missing+=(libusb-1.0-0)
have_lib 'libgomp.so.1' || missing+=(libgomp1)
[ ${#missing[@]} -eq 0 ] && exit 0

if ! command -v apt-get >/dev/null 2>&1; then
  echo "anomap setup: please install the system packages for: ${missing[*]} (no apt-get here)" >&2
  exit 1
fi
sudo=""
if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null 2>&1; then sudo="sudo"; else
    echo "anomap setup: run as root or install: apt-get install ${missing[*]}" >&2
    exit 1
  fi
fi
echo "anomap setup: installing system packages: ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -qq >/dev/null || true
$sudo apt-get install -y -qq "${missing[@]}" >/dev/null
