#!/usr/bin/env bash
# The main job, on a fresh machine: install, prove the track drivable, train a short DQN run,
# render its greedy evaluation to video and draw its figures. Everything lands in runs/.
# Budget: ~10 minutes on 2 CPU cores (QUICK_MINUTES sets the training time, default 5).
set -euo pipefail
cd "$(dirname "$0")/.."

if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ] && ! ldconfig -p | grep -q libEGL.so.1; then
  (apt-get update -qq && apt-get install -y -qq libegl1 libosmesa6 >/dev/null) || true
fi
[ -d .venv ] || python3 -m venv .venv
. .venv/bin/activate
python -m pip install -q --upgrade pip
python -m pip install -q torch==2.13.0   # CPU build; GPU users: see README
python -m pip install -q ".[train]"   # the env, the trainer, plots (TensorBoard, tqdm, matplotlib)
export MUJOCO_GL="${MUJOCO_GL:-egl}"
minutes="${QUICK_MINUTES:-5}"
run=runs/quickstart

echo "== 1. drivability proof: the scripted controller drives the paper track"
mjdrive-drive --track paper

echo "== 2. a short DQN run (dynamic start, oval track, ${minutes} min)"
mjdrive-train --name quickstart --track oval --start dynamic --seed 0 \
  --exploration-episodes 50 --eps-k-max 1500 --max-episodes 0 \
  --max-wall-time "$((minutes * 60))" --eval-every 25 --no-progress

echo "== 3. greedy evaluation from the fixed start, rendered to video"
mjdrive-eval --checkpoint "$run/best.pt" --track oval --start fixed --episodes 1 \
  --video "$run/eval_best.mp4" --camera chase --width 480 --height 360 --rays
mjdrive-eval --scripted --track oval --video "$run/scripted_oval.mp4" --camera top

echo "== 4. figures"
mjdrive-plot "$run" -o "$run/figs"
echo "done: see $run/ (eval_best.mp4, figs/, metrics.csv, tb/ for TensorBoard)"
