#!/usr/bin/env bash
# The Python package's tests: builds the package's abi3 wheel from the build `cargo test`
# and `cargo run` share (the dev profile, this machine's target and linker: no dependency is
# compiled again; the wheel for distribution, manylinux_2_28 through zig, is
# scripts/build-wheel.sh's), installs it into a fresh venv of the
# newest CPython pyenv has here (else PYTHON, default python3) and runs pytest there, then
# installs the same wheel on the oldest CPython pyenv has (3.9) and runs its `limbs` command
# and an arena with it. Ray (python/requirements-ray.txt) goes into the test venv for the
# cluster tests.
#
#   scripts/test-python.sh
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
cd "$ROOT"
W=$(mktemp -d)
trap 'rm -rf "$W"' EXIT
pip_quiet=(--quiet --disable-pip-version-check)
PYENV_ROOT=${PYENV_ROOT:-$HOME/.pyenv}
pyenv_python() { # minor version -> newest installed patch's python3, or nothing
  ls -d "$PYENV_ROOT"/versions/"$1".*/bin/python3 2>/dev/null | sort -V | tail -1 || true
}
NEWEST=$(pyenv_python 3.13)
OLDEST=$(pyenv_python 3.9)
PY=${PYTHON:-${NEWEST:-python3}}

"$PY" -m venv "$W/venv"
"$W/venv/bin/pip" install "${pip_quiet[@]}" -r python/requirements-test.txt
# Ray (the optional `ray` extra, for tests/test_cluster.py) installs while the wheel builds.
"$W/venv/bin/pip" install "${pip_quiet[@]}" -r python/requirements-ray.txt > "$W/ray-install.log" 2>&1 &
ray_install=$!
(cd python && PATH="$W/venv/bin:$PATH" maturin build --locked --quiet --profile dev \
  --compatibility linux --out "$W/wheel")
wait "$ray_install" || { cat "$W/ray-install.log"; exit 1; }
wheel=$(ls "$W"/wheel/*.whl)
echo "wheel: $(basename "$wheel") ($(du -h "$wheel" | cut -f1))"
case "$wheel" in
  *-cp39-abi3-*.whl) ;;
  *) echo "not one abi3 wheel for CPython >= 3.9: $wheel"; exit 1 ;;
esac
"$W/venv/bin/pip" install "${pip_quiet[@]}" --no-deps "$wheel"
# The `limbs` binary for the parity tests: the one `cargo test --workspace` (or `cargo run`)
# built, else built now (a `cargo build -p limbs-cli` after `cargo test --workspace` would
# resolve features for the binary alone and rebuild much of the tree).
export LIMBS_BIN=${LIMBS_BIN:-$ROOT/target/debug/limbs}
[ -x "$LIMBS_BIN" ] || cargo build --locked --quiet -p limbs-cli
# From python/tests, so that `limbs` is the installed wheel, not the source folder.
(cd python/tests && "$W/venv/bin/python" -m pytest -q -p no:cacheprovider --rootdir . -c ../pyproject.toml .)

if [ -z "$OLDEST" ]; then
  echo "note: no CPython 3.9 under $PYENV_ROOT; the oldest-Python wheel check is skipped"
  exit 0
fi
"$OLDEST" -m venv "$W/oldest"
"$W/oldest/bin/pip" install "${pip_quiet[@]}" "$wheel"
(cd "$W" && PATH="$W/oldest/bin:/usr/bin:/bin" limbs scenarios >/dev/null)
(cd "$W" && "$W/oldest/bin/python" - <<'PY'
import sys, numpy as np, gymnasium as gym, limbs
env = gym.make("limbs/Standup-v0")
obs, _ = env.reset(seed=0)
obs, r, term, trunc, info = env.step(env.action_space.sample())
assert obs["limbs"].shape == (6, limbs.OBS_DIM) and isinstance(r, float)
v = limbs.LimbsVectorEnv(num_envs=2, threads=2)
v.reset(seed=0)
v.step(np.zeros((2, 6, 5), np.float32))
m = limbs.load_model("standup/dgn/seed0")
print(f"CPython {sys.version.split()[0]}: the wheel imports, steps and loads {m.method} by name (gymnasium {gym.__version__})")
PY
)
