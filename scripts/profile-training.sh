#!/usr/bin/env bash
# Where default DGN stand-up training spends its time: `perf record` (software clock, DWARF
# call graphs) of a short run with one thread, then the share of samples under the PPO update
# and under the rollout (inclusive), and the self time by component. BENCHMARKS.md's
# "Training profile" section comes from this script.
#
#   scripts/profile-training.sh [path/to/limbs] [total_steps]   (default: target/release/limbs 20480)
# CONFIG (default configs/standup/dgn.toml) names the training config, THREADS (default 1) the
# value of env.threads; BENCHMARKS.md's A/B runs use 3d7b15a's config (scripts/ab-training.sh).
set -euo pipefail
LIMBS=$(realpath "${1:-target/release/limbs}")
STEPS=${2:-20480}
ROOT=$(cd "$(dirname "$0")/.." && pwd)
CONFIG=$(realpath "${CONFIG:-$ROOT/configs/standup/dgn.toml}")
THREADS=${THREADS:-1}
W=$(mktemp -d)
cd "$W"
perf record -e cpu-clock -F 499 --call-graph dwarf,65528 -o perf.data -- \
    "$LIMBS" train --config "$CONFIG" --set total_steps="$STEPS" \
    --set eval.every_updates=0 --set eval.episodes=1 --set eval.steps=1 --set env.threads="$THREADS" \
    --runs-dir "$W/runs" --quiet >/dev/null 2>perf-record.log
perf report -i perf.data --children --no-inline --stdio --sort sym -g none 2>/dev/null > children.txt
perf report -i perf.data --no-children --no-inline --stdio --sort sym -g none 2>/dev/null > self.txt
python3 - children.txt self.txt <<'EOF'
import re, sys

def rows(path):
    out = []
    for line in open(path):
        m = re.match(r"\s*([\d.]+)%\s+(?:([\d.]+)%\s+)?\[\.\]\s+(.*)", line)
        if m:
            out.append((float(m.group(1)), m.group(3).strip()))
    return out

children, self_ = rows(sys.argv[1]), rows(sys.argv[2])

def inclusive(pattern):
    hits = [p for p, s in children if re.search(pattern, s)]
    return max(hits) if hits else 0.0

print("inclusive share of samples (children):")
for label, pat in [
    ("PPO update (limbs_train::ppo::update)", r"limbs_train::ppo::update\b"),
    ("  backward (burn autodiff backward, before the fused path)", r"burn_autodiff::.*backward"),
    ("  fused forward (FlatPolicy::forward, forward_rows)", r"limbs_policy::fused::network::<impl limbs_policy::fused::params::FlatPolicy>::forward(_rows)?\b"),
    ("  fused backward (FlatPolicy::backward)", r"limbs_policy::fused::network::<impl limbs_policy::fused::params::FlatPolicy>::backward\b"),
    ("  RMSProp step", r"limbs_train::optim::RmsProp::step\b"),
    ("rollout (Collector::collect)", r"limbs_train::rollout::Collector::collect\b"),
    ("  physics step (VecEnv::step)", r"limbs_sim::vec_env::VecEnv::step\b"),
    ("  inference (Agent::act_rows)", r"limbs_policy::agent::Agent::act_rows\b"),
]:
    print(f"  {inclusive(pat):5.1f} %  {label}")

groups = [
    ("Rapier, parry, nalgebra (physics)", r"rapier|parry|nalgebra|simba"),
    ("matrix products: the fused path's hand-written kernel (AVX-512 or AVX2)", r"limbs_policy::fused::linalg"),
    ("matrix products: the gemm crate", r"gemm"),
    ("burn autodiff (graph, bookkeeping)", r"burn_autodiff"),
    ("burn-flex kernels and tensor plumbing", r"burn_flex|burn_backend|burn_tensor|burn_std|burn_dispatch|burn_ir|macerator|burn_nn|burn_optim|burn_core"),
    ("memcpy / memset", r"mem(cpy|move|set)|__memmove|__memset"),
    ("allocator (mimalloc, malloc)", r"\bmi_|mimalloc|_mi_|malloc|free\b|realloc"),
    ("limbs_sim (the arena's own layer)", r"limbs_sim"),
    ("limbs (our other crates)", r"limbs_"),
    ("hash maps (hashbrown)", r"hashbrown|hash"),
]
total = {g: 0.0 for g, _ in groups}
other = 0.0
for p, s in self_:
    for g, pat in groups:
        if re.search(pat, s):
            total[g] += p
            break
    else:
        other += p
print("self time by component:")
for g, _ in groups:
    print(f"  {total[g]:5.1f} %  {g}")
print(f"  {other:5.1f} %  other")
print("largest self times:")
for p, s in self_[:25]:
    print(f"  {p:5.1f} %  {s[:110]}")
EOF
cd / && rm -rf "$W"
