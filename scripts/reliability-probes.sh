#!/usr/bin/env bash
# Runs the reliability probes (a careless or hostile user against run folders and inputs)
# against a `limbs` binary and prints, per probe, its exit status and the first line of what it
# said. Fails if any probe panics (exit 101) or if a probe that must fail succeeds.
#
#   scripts/reliability-probes.sh [path/to/limbs]      (default: target/release/limbs)
set -u
LIMBS=$(realpath "${1:-target/release/limbs}")
ROOT=$(cd "$(dirname "$0")/.." && pwd)
W=$(mktemp -d)
cd "$W"
FAIL=0
# Tiny runs: one limb, two updates of 256 steps.
TINY=(--set 'env.overrides=["episode.num_limbs=1","episode.max_steps=50"]' --set env.num_envs=4
      --set ppo.steps_per_update=256 --set ppo.minibatches=4 --set total_steps=512
      --set eval.every_updates=1 --set eval.episodes=1 --set eval.steps=10 --set checkpoint_every=1 --quiet)

# probe NAME EXPECT CMD...: EXPECT is "fail" (must exit non-zero, not 101) or "ok" (must exit 0).
probe() {
    local name=$1 expect=$2
    shift 2
    local out rc
    out=$("$@" 2>&1)
    rc=$?
    local verdict=pass
    if [ $rc -eq 101 ]; then verdict="PANIC"; FAIL=1
    elif [ "$expect" = fail ] && [ $rc -eq 0 ]; then verdict="ACCEPTED"; FAIL=1
    elif [ "$expect" = ok ] && [ $rc -ne 0 ]; then verdict="FAILED"; FAIL=1
    fi
    printf '%-44s rc=%-3s %-8s %s\n' "$name" "$rc" "$verdict" "$(printf '%s' "$out" | grep -E 'error|warning|note|done|already|replacing' | head -1 | cut -c1-150)"
}

# 1. Run folders: twice into one folder, concurrently.
probe "1 first run" ok "$LIMBS" train --name a "${TINY[@]}"
probe "1 same --name again" fail "$LIMBS" train --name a "${TINY[@]}"
[ "$(wc -l < runs/a/metrics.csv)" -eq 3 ] || { echo "metrics.csv was appended to"; FAIL=1; }
probe "1 --overwrite" ok "$LIMBS" train --name a --overwrite "${TINY[@]}"
"$LIMBS" train --name c "${TINY[@]}" --set total_steps=204800 >/dev/null 2>&1 &
BG=$!
# Wait until it has logged an update: it holds its folder's lock by then.
for _ in $(seq 300); do [ -s runs/c/metrics.csv ] && break; sleep 0.1; done
probe "1 concurrent run into a live folder" fail "$LIMBS" train --name c --overwrite "${TINY[@]}"
kill $BG; wait $BG 2>/dev/null
# 2. Resume trusts the checkpoint, not an edited config.toml.
sed -i 's/^lr = .*/lr = 0.9/' runs/a/config.toml
probe "2 resume after editing config.toml" fail "$LIMBS" train --resume runs/a
rm runs/a/config.toml
probe "2 resume with config.toml removed" ok "$LIMBS" train --resume runs/a
# 3. Divergence and unvalidated optimiser settings.
probe "3 ppo.rmsprop_eps=nan" fail "$LIMBS" train --name e --set ppo.rmsprop_eps=nan "${TINY[@]}"
probe "3 ppo.rmsprop_alpha=2" fail "$LIMBS" train --name e --set ppo.rmsprop_alpha=2 "${TINY[@]}"
out=$("$LIMBS" train --name d --set ppo.lr=0.9 --set ppo.max_grad_norm=1e30 --set policy.init_log_std=-20 "${TINY[@]}" 2>&1); rc=$?
if [ $rc -eq 101 ]; then echo "3 divergence run panicked"; FAIL=1; fi
printf '%-44s rc=%-3s %s\n' "3 lr=0.9 run" "$rc" "$(printf '%s' "$out" | grep -E 'error|done' | head -1 | cut -c1-150)"
if [ -f runs/d/checkpoint.safetensors ]; then
    probe "3 the kept checkpoint loads" ok "$LIMBS" eval --model runs/d/checkpoint.safetensors --episodes 1 --steps 5
fi
mkdir -p tree3/standup/dgn && cp -r "$ROOT/models/standup/dgn/seed0" tree3/standup/dgn/seed0
sed -n 1p tree3/standup/dgn/seed0/metrics.jsonl | sed 's/"policy_loss":[^,]*/"policy_loss":null/' >> tree3/standup/dgn/seed0/metrics.jsonl
probe "3 plot over a run that logged a NaN loss" ok "$LIMBS" plot --models tree3 --out plots
# 4. A lost final model is written again; a finished run is not re-evaluated.
rm runs/a/final.safetensors
probe "4 resume a finished run, final lost" ok "$LIMBS" train --resume runs/a
[ -f runs/a/final.safetensors ] || { echo "final.safetensors not rewritten"; FAIL=1; }
ls runs/*/*.tmp 2>/dev/null && { echo ".tmp files left"; FAIL=1; }
# 5. Panics.
probe "5 limb.length=1e30" fail "$LIMBS" eval --policy random --set limb.length=1e30 --episodes 1 --steps 5
cp "$ROOT/crates/limbs-viewer/tests/fixtures/tiny.json" ok.json
python3 - <<'EOF'
import json
d = json.load(open("ok.json")); d["terrain"]["heights"] = d["terrain"]["heights"][:3]
json.dump(d, open("short.json", "w"))
EOF
probe "5 render with short heights" fail "$LIMBS" render short.json --out s.png
probe "5 replay with short heights" fail "$LIMBS" replay short.json --out s.html
python3 - <<'EOF'
import json, struct
b = open("runs/a/final.safetensors", "rb").read()
n = struct.unpack("<Q", b[:8])[0]; h = json.loads(b[8:8 + n]); data = b[8 + n:]
meta = json.loads(h["__metadata__"]["limbs"]); meta.pop("checksum", None)
h["__metadata__"]["limbs"] = json.dumps(meta)
def write(path, h, data):
    hb = json.dumps(h).encode(); open(path, "wb").write(struct.pack("<Q", len(hb)) + hb + data)
# obs_rms of the wrong length.
h2 = json.loads(json.dumps(h)); t = h2["obs_rms.mean"]; t["shape"] = [t["shape"][0] - 1]
t["data_offsets"][1] -= 8; write("short-rms.safetensors", h2, data)
# A policy tensor declared F64.
h3 = json.loads(json.dumps(h)); h3["policy.log_std"]["dtype"] = "F16"
a, z = h3["policy.log_std"]["data_offsets"]; h3["policy.log_std"]["shape"] = [(z - a) // 2]
write("f16.safetensors", h3, data)
# 10 KB of zeros inside the weights (checksum kept).
b2 = bytearray(b); b2[len(b2) - 12000:len(b2) - 2000] = bytes(10000)
open("zeroed.safetensors", "wb").write(bytes(b2))
EOF
probe "5 obs_rms of the wrong length" fail "$LIMBS" eval --model short-rms.safetensors --episodes 1 --steps 5
probe "5 tensor stored as F16" fail "$LIMBS" eval --model f16.safetensors --episodes 1 --steps 5
# A reader that is gone before limbs writes (as `| head` is once it has its lines).
(sleep 0.3; exec "$LIMBS" scenarios 2> pipe-stderr.txt) | true; rc=${PIPESTATUS[0]}
printf '%-44s rc=%-3s %s\n' "5 limbs scenarios | (closed pipe)" "$rc" "$(head -1 pipe-stderr.txt)"
if [ "$rc" -eq 101 ] || grep -q panicked pipe-stderr.txt; then FAIL=1; fi
# 6. Silent wrong results.
probe "6 10 KB zeroed inside the weights" fail "$LIMBS" eval --model zeroed.safetensors --episodes 1 --steps 5
mkdir -p tree/standup/dgn && cp -r "$ROOT/models/locomotion/dgn/seed0" tree/standup/dgn/seed0
probe "6 locomotion model under standup/" fail "$LIMBS" suite --models tree --out suite-out --episodes 1 --steps 5 --limb-sweep 1
probe "6 --name ../../x" fail "$LIMBS" train --name ../../x "${TINY[@]}"
probe "6 render eye = target" fail "$LIMBS" render ok.json --out e.png --eye 1,1,1 --target 1,1,1
: > empty.toml
probe "6 empty scenario file" fail "$LIMBS" eval --policy random --scenario empty.toml --episodes 1 --steps 5
probe "6 max_height on a flat generator" fail "$LIMBS" eval --policy random --set terrain.generator.max_height=0.3 --episodes 1 --steps 5
probe "6 --help's total_steps example" ok bash -c "'$LIMBS' train --help | grep total_steps=1000000"
# 7. Fragile suite.
mkdir -p tree2/standup/dgn && cp -r "$ROOT/models/standup/dgn/seed0" tree2/standup/dgn/seed0 && cp -r "$ROOT/models/standup/dgn/seed0" tree2/standup/dgn/seed1
head -c 1000 tree2/standup/dgn/seed1/final.safetensors > x && mv x tree2/standup/dgn/seed1/final.safetensors
probe "7 one corrupt model in the tree" fail "$LIMBS" suite --models tree2 --out suite2 --episodes 1 --steps 5 --limb-sweep 1
[ -f suite2/table1.md ] || { echo "the suite wrote no tables for the good models"; FAIL=1; }
# (As root, permissions do not stop writing: a file where the folder should be does.)
probe "7 unwritable --out" fail "$LIMBS" suite --models tree2 --out ok.json/x --episodes 1 --steps 5
# 8. Unbounded inputs.
probe "8 2000x2000 terrain" fail "$LIMBS" eval --policy random --set terrain.tiles_x=2000 --set terrain.tiles_y=2000 --episodes 1 --steps 5
probe "8 record 200k frames" fail "$LIMBS" record --policy random --steps 200000 --out big.json

cd / && rm -rf "$W"
[ $FAIL -eq 0 ] && echo "all probes: a clear error or the correct behaviour" || echo "SOME PROBES FAILED"
exit $FAIL
