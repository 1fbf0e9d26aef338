#!/usr/bin/env sh
# The fully supervised baseline rows of docs/RESULTS.md (issue 13): the same network, its
# NOCS branch trained by L1 on ground-truth NOCS (`draco train --stage supervised`, the only
# place ground truth enters training). Not a shipped model: models/baselines/ is not
# installed with the package. Data as in export/reproduce_car_v1.sh and
# export/reproduce_airplane_v1.sh (first generator, seeds 0 and 1); the held-out renders as in
# export/reproduce_car.sh (seeds 7105, 7107). On 2 CPU cores, one thread per run with
# another run beside it: ~50 min per training, ~15 min per evaluate.
set -eu
# Car: from the car's stage-1 weights (a stage-1 model: no DRACO NOCS in it), the flags of
# the car's stage 2 (export/reproduce_car.sh).
draco train --data data/car --out runs/car-supervised --stage supervised \
    --init models/car-stage1.pt --lr 5e-5 --lr-nocs 2e-3 --epochs 2 --seed 0 \
    --nocs-trains-encoder --threads 1
# Airplane: no airplane stage-1 checkpoint was kept; the session-4 airplane's weights
# (shipped until session 12) with its NOCS branch replaced by a fresh one (the trainer does
# that for this stage), so the encoder has seen DRACO's L_nocs (its stage 2 trained the
# encoder), the NOCS branch has not.
draco train --data data/airplane --out runs/airplane-supervised --stage supervised \
    --init models/airplane-stage2.pt --lr 5e-5 --lr-nocs 2e-3 --epochs 2 --seed 0 \
    --nocs-trains-encoder --threads 1
for c in car airplane; do
    R=runs/$c-supervised
    draco export $R/checkpoint.pt -o $R/pre.onnx --frame-data data/$c
    python benchmarks/ransac_threshold.py --model $R/pre.onnx --data data/$c --every 2
done
