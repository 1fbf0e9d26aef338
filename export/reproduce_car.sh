#!/usr/bin/env sh
# The commands behind models/car.onnx (stage 1: depth and mask). Same seeds,
# same data; training on 2 CPU cores took about 80 minutes.
set -eu
draco render --category car --instances 250 --views 50 --size 128x128 --seed 0 \
    --out data/car --workers 2
draco train --data data/car --out runs/car-stage1 --stage depth --epochs 7 --seed 0
draco export runs/car-stage1/checkpoint.pt -o models/car.onnx
python benchmarks/eval_stage1.py --model models/car.onnx --data data/car --split test
