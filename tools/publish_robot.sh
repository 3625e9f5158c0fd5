#!/usr/bin/env bash
# Makes a finished run of a robot's preset (`gait train --preset a1`, …) the
# committed policy of that robot in policies/ROBOT/: its final checkpoint,
# config and learning curve, the ONNX with its deploy contract, and gait's
# eval (the test `crates/gait/tests/robot_policies.rs` checks it walks).
#
#   tools/publish_robot.sh runs/NAME ROBOT [ITERATION]
#
# Needs a release build and PyPI's example-robot-data (the robot's URDF).
set -euo pipefail
run=${1:?usage: tools/publish_robot.sh RUN_DIR ROBOT [ITERATION]}
robot=${2:?usage: tools/publish_robot.sh RUN_DIR ROBOT [ITERATION]}
it=${3:-$(ls "$run" | sed -n 's/^model_\([0-9]*\)\.safetensors$/\1/p' | sort -n | tail -1)}
out=policies/$robot
gait=target/release/gait
[ -f "$run/model_$it.safetensors" ] || { echo "$run/model_$it.safetensors: no such checkpoint" >&2; exit 2; }
mkdir -p "$out"
cp "$run/model_$it.safetensors" "$out/model.safetensors"
cp "$run/config.toml" "$out/config.toml"
cp "$run/learning_curve.png" "$out/learning_curve.png"
"$gait" export --checkpoint "$out/model.safetensors" --onnx "$out/policy.onnx"
tmp=$(mktemp -d)
"$gait" eval --checkpoint "$out/model.safetensors" --json --out "$tmp" > "$out/eval.json"
cp "$tmp"/eval_model_velocity.png "$out/eval_velocity.png"
"$gait" eval --checkpoint "$out/model.safetensors" --out "$tmp" | tail -12
rm -rf "$tmp"
