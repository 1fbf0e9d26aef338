#!/usr/bin/env sh
# The commands behind models/car.onnx. Same seeds, same data. On 2 CPU cores:
# render ~2 min, stage 1 ~80 min, C3DPO ~4 min, stage 2 ~2 h, evaluate ~2 min.
set -eu
draco render --category car --instances 250 --views 50 --size 128x128 --seed 0 \
    --randomize none --out data/car --workers 2
# Stage 1: depth and mask (the shipped weights models/car-stage1.pt stopped at step 6,500).
draco train --data data/car --out runs/car-stage1 --stage depth --epochs 7 --seed 0
# C3DPO on the training split's 2D keypoints.
draco train --data data/car --out runs/car-c3dpo --stage c3dpo --epochs 60 --seed 0
# Stage 2: the NOCS decoder from N_depth and L_geo; depth and mask keep training.
draco train --data data/car --out runs/car-stage2b --stage nocs \
    --init models/car-stage1.pt --c3dpo runs/car-c3dpo/c3dpo.pt \
    --lr 2e-5 --lr-nocs 2e-3 --geo 0.2 --epochs 1 --seed 0
draco train --data data/car --out runs/car-stage2c --stage nocs \
    --init runs/car-stage2b/checkpoint.pt --c3dpo runs/car-c3dpo/c3dpo.pt \
    --lr 2e-5 --lr-nocs 2e-3 --geo 0.2 --epochs 1 --seed 1
# Two more epochs from it (this is models/car-stage2.pt).
draco train --data data/car --out runs/car-stage2d --stage nocs \
    --init runs/car-stage2c/checkpoint.pt --c3dpo runs/car-c3dpo/c3dpo.pt \
    --lr 2e-5 --lr-nocs 2e-3 --geo 0.2 --epochs 2 --seed 2
# Export with the documented NOCS frame (+y up, +z front) picked on the val split and the
# calibrated mask; pick the RANSAC inlier distance on val (it printed 0.05); export with it,
# evaluate, and export again with the report in the card (the same bytes).
draco export runs/car-stage2d/checkpoint.pt -o runs/car-stage2d/pre.onnx --frame-data data/car
python benchmarks/ransac_threshold.py --model runs/car-stage2d/pre.onnx --data data/car --every 2
draco export runs/car-stage2d/checkpoint.pt -o models/car.onnx --frame-data data/car \
    --ransac-threshold 0.05
draco evaluate --model models/car.onnx --data data/car --split test --out reports/car \
    --c3dpo runs/car-c3dpo/c3dpo.pt --every 2
draco export runs/car-stage2d/checkpoint.pt -o models/car.onnx --frame-data data/car \
    --ransac-threshold 0.05 --metrics reports/car/metrics.json
