#!/usr/bin/env bash
# The Python package's tests: builds `limbs-arena` (python/) into a fresh venv with maturin
# in the dev profile (sharing `cargo test`'s build), runs pytest on it, then builds one abi3
# wheel and imports it on the oldest and the newest CPython that pyenv has here.
#
#   scripts/test-python.sh            # PYTHON (default python3) runs the tests
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
cd "$ROOT"
PY=${PYTHON:-python3}
W=$(mktemp -d)
trap 'rm -rf "$W"' EXIT
pip_quiet=(--quiet --disable-pip-version-check)

"$PY" -m venv "$W/venv"
"$W/venv/bin/pip" install "${pip_quiet[@]}" -r python/requirements-test.txt
# The `limbs` binary for the parity tests (already built by `cargo test --workspace`).
cargo build --locked --quiet -p limbs-cli
export LIMBS_BIN="$ROOT/target/debug/limbs"
(cd python && VIRTUAL_ENV="$W/venv" PATH="$W/venv/bin:$PATH" maturin develop --locked --quiet)
(cd python && "$W/venv/bin/python" -m pytest -q -p no:cacheprovider)

# One abi3 wheel for every CPython >= 3.9: build it, install and use it on the oldest and
# the newest interpreter pyenv has here.
(cd python && "$W/venv/bin/maturin" build --locked --quiet --profile dev --out "$W/wheel")
wheel=$(ls "$W"/wheel/*.whl)
echo "wheel: $(basename "$wheel")"
PYENV_ROOT=${PYENV_ROOT:-$HOME/.pyenv}
for v in 3.9 3.13; do
  py=$(ls -d "$PYENV_ROOT"/versions/"$v".*/bin/python3 2>/dev/null | sort -V | tail -1 || true)
  if [ -z "$py" ]; then
    echo "note: no CPython $v under $PYENV_ROOT; wheel import check skipped for it"
    continue
  fi
  "$py" -m venv "$W/py$v"
  "$W/py$v/bin/pip" install "${pip_quiet[@]}" "$wheel"
  "$W/py$v/bin/python" - <<'PY'
import sys, numpy as np, gymnasium as gym, limbs
env = gym.make("limbs/Standup-v0")
obs, _ = env.reset(seed=0)
obs, r, term, trunc, info = env.step(env.action_space.sample())
assert obs["limbs"].shape == (6, limbs.OBS_DIM) and isinstance(r, float)
print(f"CPython {sys.version.split()[0]}: limbs imports and steps (gymnasium {gym.__version__})")
PY
done
