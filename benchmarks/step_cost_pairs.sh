#!/usr/bin/env bash
# The figures of issue 34's "Python around a step": this checkout against a base checkout as
# interleaved pairs (benchmarks/compare_commits.py: Gymnasium, vector x8 on 1 and 2 threads,
# paper and oval), and the step profile (benchmarks/step_profile.py) of both, base first.
# Run it on an idle machine, from the repository root; it writes OUT/compare_<name>.{txt,json}
# and OUT/step_profile_{<name>,this}.{txt,json}.
#   bash benchmarks/step_cost_pairs.sh BASE_COMMIT [OUT]      e.g. main, or beae99c
# The base is checked out (detached) at /tmp/mjdrive-base-<name> unless it is there already.
# About 3 minutes on the 2-core AMD EPYC VM when idle (the pairs ~2 min, each profile ~30 s);
# REPEATS (9), STEPS (3000) and CALLS (3000) override the sizes, PYTHON the interpreter.
set -euo pipefail
base_commit="${1:?usage: bash benchmarks/step_cost_pairs.sh BASE_COMMIT [OUT]}"
out="${2:-benchmarks/out}"
name="$(git rev-parse --short "$base_commit")"
base="/tmp/mjdrive-base-$name"
python="${PYTHON:-python}"
repeats="${REPEATS:-9}" steps="${STEPS:-3000}" calls="${CALLS:-3000}"
mkdir -p "$out"
export MUJOCO_GL="${MUJOCO_GL:-egl}"
if [ ! -d "$base" ]; then
  git worktree add --detach "$base" "$base_commit"
fi
note="this checkout ($(git rev-parse --short HEAD)$(git diff --quiet || echo ', dirty')) against $base_commit ($name); load average at the start: $(cut -d' ' -f1-3 /proc/loadavg)"
"$python" benchmarks/compare_commits.py "$base" . --track paper oval --repeats "$repeats" --steps "$steps" \
  --note "$note" --json "$out/compare_$name.json" | tee "$out/compare_$name.txt"
"$python" benchmarks/step_profile.py --checkout "$base" --track paper oval --calls "$calls" \
  --note "$note: the base" --json "$out/step_profile_$name.json" | tee "$out/step_profile_$name.txt"
"$python" benchmarks/step_profile.py --track paper oval --calls "$calls" \
  --note "$note: this checkout" --json "$out/step_profile_this.json" | tee "$out/step_profile_this.txt"
