#!/usr/bin/env sh
# The commands behind the session-4 airplane (models/airplane.onnx until session 12; its
# weights are models/airplane-stage2.pt, where export/reproduce_airplane.sh starts). Same
# seeds, same data. On 2 CPU cores
# (times with a car run beside it, one core each): render ~3 min, C3DPO ~2 min,
# stage 1 ~40 min, stage 2 ~90 min + ~115 min (the encoder run, alone), evaluate ~3 min.
set -eu
draco render --category airplane --instances 250 --views 50 --size 128x128 --seed 1 \
    --randomize none --out data/airplane --workers 2
# C3DPO on the training split's 2D keypoints (14 per airplane).
draco train --data data/airplane --out runs/airplane-c3dpo --stage c3dpo --epochs 60 --seed 0
# Stage 1, depth and mask, fine-tuned from the car's stage-1 weights (2 epochs, not 7).
draco train --data data/airplane --out runs/airplane-stage1 --stage depth \
    --init models/car-stage1.pt --epochs 2 --seed 0
# Stage 2: the NOCS decoder from N_depth and L_geo; depth and mask keep training. The
# shipped runs/airplane-stage2 predates the rule that keypoints count only on the mask
# (commit "T_cano: a keypoint counts only where it lies on the training mask"), so a
# rerun of this first command computes its T_cano slightly differently.
draco train --data data/airplane --out runs/airplane-stage2 --stage nocs \
    --init runs/airplane-stage1/checkpoint.pt --c3dpo runs/airplane-c3dpo/c3dpo.pt \
    --lr 2e-5 --lr-nocs 2e-3 --geo 0.2 --epochs 2 --seed 0
# One more epoch from it.
draco train --data data/airplane --out runs/airplane-stage2b --stage nocs \
    --init runs/airplane-stage2/checkpoint.pt --c3dpo runs/airplane-c3dpo/c3dpo.pt \
    --lr 2e-5 --lr-nocs 2e-3 --geo 0.2 --epochs 1 --seed 1
# Five epochs in which L_nocs also trains the encoder (this is models/airplane-stage2.pt;
# it ran as 500 steps, then --resume with the same flags).
draco train --data data/airplane --out runs/airplane-enc --stage nocs \
    --init runs/airplane-stage2b/checkpoint.pt --c3dpo runs/airplane-c3dpo/c3dpo.pt \
    --lr 1e-4 --lr-nocs 2e-3 --geo 0.2 --epochs 5 --seed 3 --nocs-trains-encoder
# Export with the documented NOCS frame and the calibrated mask, pick the RANSAC inlier
# distance on val (it printed 0.12), export with it, evaluate, and export again with the
# report in the card (the same bytes).
R=runs/airplane-enc
draco export $R/checkpoint.pt -o $R/pre.onnx --frame-data data/airplane
python benchmarks/ransac_threshold.py --model $R/pre.onnx --data data/airplane --every 2
draco export $R/checkpoint.pt -o models/airplane.onnx --frame-data data/airplane \
    --ransac-threshold 0.12
draco evaluate --model models/airplane.onnx --data data/airplane --split test \
    --out reports/airplane --c3dpo runs/airplane-c3dpo/c3dpo.pt --every 2
draco export $R/checkpoint.pt -o models/airplane.onnx --frame-data data/airplane \
    --ransac-threshold 0.12 --metrics reports/airplane/metrics.json
# Session 8: mirror averaging, as export/reproduce_car.sh (val: data/airplane, seed 1, and
# data/airplane-mix, whose val split is data/airplane-dr's, seed 101; held out: 7107, 7108).
for D in airplane airplane-mix; do for F in --no-flip --flip; do
    draco evaluate --model models/airplane.onnx --data data/$D --split val --align-split val \
        --every 4 --resamples 0 $F --out reports/val/airplane-$D$F
done; done
draco export models/airplane.onnx -o models/airplane.onnx --flip
draco render --category airplane --instances 62 --views 50 --size 128x128 --seed 7107 \
    --randomize none --out data/eval6-airplane-plain --workers 2
draco render --category airplane --instances 62 --views 50 --size 128x128 --seed 7108 \
    --randomize framing,scene,background,occluders,camera --out data/eval7-airplane-dr --workers 2
draco evaluate --model models/airplane.onnx --data data/eval6-airplane-plain --split train \
    --align-split val --every 2 --c3dpo models/airplane-c3dpo.pt --baseline-kps \
    --supervised models/baselines/airplane-supervised.onnx --flip \
    --out reports/fresh/airplane-plain-flip
for F in --flip --no-flip; do
    draco evaluate --model models/airplane.onnx --data data/eval7-airplane-dr --split train \
        --align-split val --every 2 $F --out reports/fresh/airplane-dr$F
done
draco export models/airplane.onnx -o models/airplane.onnx \
    --metrics reports/fresh/airplane-plain-flip/metrics.json
