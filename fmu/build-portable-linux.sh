#!/usr/bin/env bash
# Builds the FMU library for Linux against glibc 2.17 (RHEL/CentOS 7 and every later
# distribution), stripped, and prints its path. A library linked on this machine needs its own
# glibc (2.34 and newer symbols): it would not load on RHEL/Rocky 8, Ubuntu 20.04 or SLES 15.
#
# Zig links against stub libraries of the glibc version named in the target triple, so the
# result can only ask for symbol versions up to 2.17; cargo-zigbuild makes zig cargo's C
# compiler and linker. Both come from PyPI (pinned) into a venv in the target directory, so a
# clean clone needs only python3. The tests call this script (tests/support/mod.rs) and
# `tibiafmu package` prefers its output (src/fmi/package.rs, PORTABLE_LIBRARY).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
target="${CARGO_TARGET_DIR:-$root/target}"
venv="$target/zig-venv"
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install -q --disable-pip-version-check ziglang==0.13.0 cargo-zigbuild==0.24.1 >&2
cd "$root"
# cargo-zigbuild runs zig as `python -m ziglang` when no `zig` is on PATH: the venv's first
PATH="$venv/bin:$PATH" cargo-zigbuild zigbuild --profile fmu -p tibiafmu-fmu --target x86_64-unknown-linux-gnu.2.17 >&2
echo "$target/x86_64-unknown-linux-gnu/fmu/libtibiafmu_fmu.so"
