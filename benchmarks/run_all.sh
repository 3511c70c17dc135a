#!/usr/bin/env bash
# Every benchmark whose figures the README and docs quote, one after the other, on a machine
# left idle for the run; each writes its JSON (machine included) under OUT.
#   bash benchmarks/run_all.sh docs/benchmarks
set -euo pipefail
out="${1:-benchmarks/out}"
mkdir -p "$out"
export MUJOCO_GL="${MUJOCO_GL:-egl}"
python benchmarks/env_speed.py --track paper --json "$out/env_speed_paper.json" | tee "$out/env_speed_paper.txt"
python benchmarks/env_speed.py --track oval --json "$out/env_speed_oval.json" | tee "$out/env_speed_oval.txt"
python benchmarks/env_speed.py --track technical --procgen --skip shimmy sync2 async2 vector_t1 vector_t2 --json "$out/env_speed_procgen.json" | tee "$out/env_speed_procgen.txt"
python benchmarks/procgen_validity.py --tracks 200 --drive 20 --json "$out/procgen_validity.json" | tee "$out/procgen_validity.txt"
python benchmarks/train_speed.py --track paper --steps 15000 --repeat 5 --json "$out/train_speed_paper.json" | tee "$out/train_speed_paper.txt"
python benchmarks/step_profile.py --track paper oval --json "$out/step_profile.json" | tee "$out/step_profile.txt"
python benchmarks/inference_speed.py --json "$out/inference_speed.json" | tee "$out/inference_speed.txt"
python benchmarks/render_speed.py | tee "$out/render_speed.txt"
python benchmarks/eval_cost.py --repeats 3 --json "$out/eval_cost.json" | tee "$out/eval_cost.txt"
