#!/usr/bin/env bash
# Builds the Python package's wheel (python/): one abi3 wheel for CPython >= 3.9, tagged
# manylinux_2_28 (glibc 2.28 and newer: Debian 10+, Ubuntu 18.10+, RHEL/Rocky 8+), linked
# through zig so that it asks for no newer glibc symbol than 2.28. It holds the native core,
# the `limbs` command, the shipped models, training configs and sweeps.
#
#   scripts/build-wheel.sh                    # release build -> target/wheels/
#   scripts/build-wheel.sh --profile dev --out DIR
#
# Needs maturin and ziglang (python/requirements-build.txt pins both) on the PATH's Python.
set -euo pipefail
cd "$(dirname "$0")/../python"
args=(--release --out ../target/wheels)
[ $# -gt 0 ] && args=("$@")
python3 -c "import ziglang" 2>/dev/null || {
  echo "ziglang is not installed for $(command -v python3): pip install -r python/requirements-build.txt"
  exit 1
}
exec maturin build --locked --quiet --zig --compatibility manylinux_2_28 "${args[@]}"
