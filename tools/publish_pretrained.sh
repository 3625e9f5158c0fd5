#!/usr/bin/env bash
# Makes a finished run of the default preset the pretrained Go2 in
# policies/go2/: its final checkpoint and config, its first metrics rows (the
# test `crates/gait/tests/pretrained.rs` reproduces them), the ONNX and its
# deploy contract, gait's eval, the sim-to-sim report on Menagerie's Go2 and
# the transfer table (3 start seeds); and the README's figures of them.
#
#   tools/publish_pretrained.sh runs/NAME [ITERATION]
#
# Needs a release build (cargo build --release), and for the MuJoCo parts
# `pip install mujoco onnxruntime` and ../shared (Menagerie's Go2).
set -euo pipefail
run=${1:?usage: tools/publish_pretrained.sh RUN_DIR [ITERATION]}
it=${2:-$(ls "$run" | sed -n 's/^model_\([0-9]*\)\.safetensors$/\1/p' | sort -n | tail -1)}
out=policies/go2
gait=target/release/gait
[ -f "$run/model_$it.safetensors" ] || { echo "$run/model_$it.safetensors: no such checkpoint" >&2; exit 2; }
mkdir -p "$out"
cp "$run/model_$it.safetensors" "$out/model.safetensors"
cp "$run/config.toml" "$out/config.toml"
head -51 "$run/metrics.csv" > "$out/metrics.csv"
cp "$run/learning_curve.png" "$out/learning_curve.png"
"$gait" export --checkpoint "$out/model.safetensors" --onnx "$out/policy.onnx"
tmp=$(mktemp -d)
"$gait" eval --checkpoint "$out/model.safetensors" --json --out "$tmp" > "$out/eval.json"
cp "$tmp"/eval_model_velocity.png "$out/eval_velocity.png"
# The README's figures of the run.
cp "$out/eval_velocity.png" docs/eval-velocity-cpu.png
cp "$out/learning_curve.png" docs/learning-curve-cpu.png
rm -rf "$tmp"
python3 tools/sim2sim_mujoco.py "$out/policy.onnx" --gait-eval "$out/eval.json" \
  --out "$out/sim2sim.json" --plot docs/sim2sim-velocity-go2.png || [ $? -eq 1 ]
python3 tools/transfer_table.py "$out/model.safetensors" "$out/policy.onnx" --envs 16 \
  --seeds 7 8 9 --json "$out/transfer.json"
