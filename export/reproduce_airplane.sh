#!/usr/bin/env sh
# The commands behind models/airplane.onnx (session 12): from the session-4 airplane of
# export/reproduce_airplane_v1.sh (models/airplane-stage2.pt), stage 2 on mixed randomized
# and first-generator views, stage 1 on randomized views, stage 2 on the mix again, then
# two stage-2 runs on the first generator's views (runs/airplane-s2c, runs/airplane-s2d;
# docs/RESULTS.md, "Retraining the airplane", third to sixth attempts). Each run was
# measured on val and only the last passed the shipping rule. The weights of the steps
# are models/airplane-mix3.pt, airplane-dr-s1.pt, airplane-dr-s2.pt and airplane-s2d.pt.
set -eu
draco render --category airplane --instances 250 --views 50 --size 128x128 --seed 1 \
    --randomize none --out data/airplane --workers 2
draco render --category airplane --instances 250 --views 50 --size 128x128 --seed 101 \
    --randomize framing,scene,background,occluders,camera --out data/airplane-dr --workers 2
python scripts/mix_datasets.py data/airplane-mix data/airplane-dr data/airplane --prefixes dr,plain
# Session 7, stage 2 from the shipped weights on the mix (models/airplane-mix3.pt).
draco train --data data/airplane-mix --out runs/airplane-mix3 --stage nocs \
    --init models/airplane-stage2.pt --c3dpo models/airplane-c3dpo.pt --lr 1e-4 \
    --lr-nocs 5e-4 --geo 0.2 --epochs 1 --seed 4 --nocs-trains-encoder --threads 1
# Session 7, stage 1 on randomized airplanes from it, depth range widened for the framing
# (stopped at the end of the session; models/airplane-dr-s1.pt is its last checkpoint).
draco train --data data/airplane-dr --out runs/airplane-dr-s1 --stage depth \
    --init models/airplane-mix3.pt --epochs 8 --lr 1e-4 --seed 5 --depth-range 0.4,8 --threads 2
# Session 8 started stage 2 on data/airplane-mix from models/airplane-dr-s1.pt and stopped
# it at step 500; session 9 resumed it (--resume, same flags) to step 4,800: the weights are
# models/airplane-dr-s2.pt (not shipped: docs/RESULTS.md, "fourth attempt").
draco train --data data/airplane-mix --out runs/airplane-s2b --stage nocs \
    --init models/airplane-dr-s1.pt --c3dpo models/airplane-c3dpo.pt --lr 5e-5 \
    --lr-nocs 2e-3 --geo 0.2 --epochs 2 --seed 0 --nocs-trains-encoder --threads 2
R=runs/airplane-s2b
draco export $R/checkpoint.pt -o $R/pre.onnx --frame-data data/airplane-mix
python benchmarks/ransac_threshold.py --model $R/pre.onnx --data data/airplane --every 4
draco export $R/checkpoint.pt -o $R/m.onnx --frame-data data/airplane-mix \
    --ransac-threshold 0.15 --flip
for D in airplane airplane-mix; do
    draco evaluate --model $R/m.onnx --data data/$D --split val --align-split val \
        --every 4 --resamples 0 --flip --out reports/val9/cand-$D--flip
done
python benchmarks/real_photos.py --data ../shared/realdev --airplane-model $R/m.onnx \
    --sources voc,wild/airplane
# Next: stage 2 from models/airplane-dr-s2.pt on the first generator's views (data/airplane)
# to give the NOCS its shared frame back, choosing on both val splits with --flip. Started
# in session 9's last 40 minutes (T_cano, then the first checkpoints); if runs/airplane-s2c
# survives, continue it with the same command and --resume.
draco train --data data/airplane --out runs/airplane-s2c --stage nocs \
    --init models/airplane-dr-s2.pt --c3dpo models/airplane-c3dpo.pt --lr 1e-5 \
    --lr-nocs 2e-3 --geo 0.2 --epochs 2 --seed 0 --nocs-trains-encoder --threads 2
# Session 10: restarted with --checkpoint-every 200, stopped at its step-200 checkpoint
# (the CPU went to the GrabCut measurements); continue with the command above plus
# --resume --checkpoint-every 200 if runs/airplane-s2c survives.
# Session 11: resumed as above to step 2,400, exported and measured on val
# (docs/RESULTS.md, "fifth attempt"): frame back, pose mean over the val splits 36.25 ->
# 36.08, so not shipped.
# A candidate's choices on val: the RANSAC distance, then the GrabCut band on both splits.
choose_on_val() {
    draco export $1/checkpoint.pt -o $1/pre.onnx --frame-data data/airplane --flip
    python benchmarks/ransac_threshold.py --model $1/pre.onnx --data data/airplane --every 4
    for D in airplane airplane-mix; do
        python benchmarks/grabcut_band.py --model $1/pre.onnx --data data/$D --every 4 \
            --bands 0.1,0.9:0.03,0.97:0.01,0.99:0.003,0.997:0.001,0.999:0,1
    done
}
R=runs/airplane-s2c
choose_on_val $R
draco export $R/checkpoint.pt -o $R/m.onnx --frame-data data/airplane \
    --ransac-threshold 0.09 --flip --grabcut 0.01,0.99
for D in airplane-mix airplane; do
    draco evaluate --model $R/m.onnx --data data/$D --split val --align-split val \
        --every 4 --resamples 0 --out reports/val11/s2c-$D
done
python benchmarks/real_photos.py --data ../shared/realdev --airplane-model $R/m.onnx \
    --sources voc,wild/airplane
# Session 11, last 50 minutes: a continuation from s2c on the same views at half the NOCS
# lr, to see whether the first-generator pose climbs past the shipped 72.5 (the rule's
# pose mean needs about 71.9 there with s2c's 0.6 on randomized views). Session 12
# finished it (the same command with --resume, from its step-1,800 checkpoint).
draco train --data data/airplane --out runs/airplane-s2d --stage nocs \
    --init runs/airplane-s2c/checkpoint.pt --c3dpo models/airplane-c3dpo.pt --lr 1e-5 \
    --lr-nocs 1e-3 --geo 0.2 --epochs 2 --seed 1 --nocs-trains-encoder --threads 2 \
    --checkpoint-every 200
# Session 12: measured as s2c (the RANSAC distance printed 0.15, the band 0.01 / 0.99 on
# both val splits); the pose and mask means over the val splits both rise, so it ships.
R=runs/airplane-s2d
choose_on_val $R
draco export $R/checkpoint.pt -o models/airplane.onnx --frame-data data/airplane \
    --ransac-threshold 0.15 --flip --grabcut 0.01,0.99
for D in airplane airplane-mix; do
    draco evaluate --model models/airplane.onnx --data data/$D --split val --align-split val \
        --every 4 --resamples 0 --out reports/val11/s2d-$D
done
# Held out (seeds 7107 and 7108, rendered in export/reproduce_airplane_v1.sh), real photos,
# and the card given the first report (the same graph bytes).
draco evaluate --model models/airplane.onnx --data data/eval6-airplane-plain --split train \
    --align-split val --every 2 --c3dpo models/airplane-c3dpo.pt --baseline-kps \
    --supervised models/baselines/airplane-supervised.onnx --flip --grabcut \
    --out reports/fresh12/airplane-s2d-plain
draco evaluate --model models/airplane.onnx --data data/eval7-airplane-dr --split train \
    --align-split val --every 2 --out reports/fresh12/airplane-s2d-dr
python benchmarks/real_photos.py --data ../shared/realdev --airplane-model models/airplane.onnx \
    --sources voc,wild/airplane
draco export models/airplane.onnx -o models/airplane.onnx \
    --metrics reports/fresh12/airplane-s2d-plain/metrics.json
# Session 19 (docs/RESULTS.md, "Session 19"): the band read relative to each photo's
# highest probability, chosen on both val splits; the card records it; the held-out
# renders (export/reproduce_airplane_v1.sh) measured again with it.
for D in airplane airplane-dr; do
    python benchmarks/grabcut_band.py --model airplane --data data/$D --every 4 --threads 1 \
        --bands 0.03,0.97:0.01,0.99:0.003,0.997 --relative
done
draco export models/airplane.onnx -o models/airplane.onnx --grabcut 0.01,0.99,relative
python benchmarks/real_photos.py --data ../shared/realdev --airplane-model models/airplane.onnx \
    --sources voc,wild/airplane
draco evaluate --model models/airplane.onnx --data data/eval6-airplane-plain --split train \
    --align-split val --every 2 --c3dpo models/airplane-c3dpo.pt --baseline-kps \
    --supervised models/baselines/airplane-supervised.onnx --flip --grabcut \
    --out reports/fresh19/airplane-plain
draco evaluate --model models/airplane.onnx --data data/eval7-airplane-dr --split train \
    --align-split val --every 2 --out reports/fresh19/airplane-dr
draco export models/airplane.onnx -o models/airplane.onnx \
    --metrics reports/fresh19/airplane-plain/metrics.json
# The shipped card on renders of seeds never used before (docs/RESULTS.md, "Session 19").
draco render --category airplane --instances 62 --views 50 --size 128x128 --seed 7109 \
    --randomize none --out data/eval19-airplane-plain --workers 2
draco evaluate --model models/airplane.onnx --data data/eval19-airplane-plain --split train \
    --align-split val --every 2 --out reports/fresh19/airplane-plain-7109
draco render --category airplane --instances 62 --views 50 --size 128x128 --seed 7110 \
    --randomize framing,scene,background,occluders,camera --out data/eval19-airplane-dr --workers 2
draco evaluate --model models/airplane.onnx --data data/eval19-airplane-dr --split train \
    --align-split val --every 2 --out reports/fresh19/airplane-dr-7110
# Session 20 (docs/RESULTS.md, "Session 20"): the input size, as the car's in session 18:
# session 7's stage 1 (runs/airplane-dr-s1 above, 128 px) exactly, on its scenes at 192.
draco render --category airplane --instances 250 --views 50 --size 192x192 --seed 101 \
    --randomize framing,scene,background,occluders,camera --out data/airplane-dr-192 --workers 2
R=runs/airplane-dr-s1-192
# Each epoch's checkpoint copied once metrics.jsonl has its line (before the next
# checkpoint replaces it).
(for e in 1 2 3 4 5 6 7; do
   while ! grep -q "\"epoch\": $e," $R/metrics.jsonl 2>/dev/null; do sleep 15; done
   cp $R/checkpoint.pt $R/epoch$e.pt
 done) &
draco train --data data/airplane-dr-192 --out $R --stage depth --init models/airplane-mix3.pt \
    --epochs 8 --lr 1e-4 --seed 5 --depth-range 0.4,8 --threads 2 --checkpoint-every 400
# The 128 run's masks on the photos, and each 192 checkpoint's (no mirror averaging: a
# stage-1 model has no NOCS frame).
mkdir -p runs/air-s1-128
draco export models/airplane-dr-s1.pt -o runs/air-s1-128/m.onnx --grabcut 0.01,0.99,relative
python benchmarks/real_photos.py --data ../shared/realdev --airplane-model runs/air-s1-128/m.onnx \
    --sources voc,wild/airplane --no-flip
# Session 20 stopped the run in epoch 6 (its last checkpoint every 400 steps): continue with
# the draco train command above plus --resume, the copier loop for the epochs not yet copied.
# Session 21: the run resumed from its step-6,000 checkpoint to the end (the command above
# plus --resume), epochs 6-8 measured as the others, and the GrabCut-snapped val masks.
cp $R/checkpoint.pt $R/epoch8.pt
python scripts/keep_weights.py $R/epoch8.pt models/airplane-dr-s1-192.pt     # the weights kept in git
for e in 6 7 8; do
    draco export $R/epoch$e.pt -o $R/epoch$e.onnx --grabcut 0.01,0.99,relative
    python benchmarks/real_photos.py --data ../shared/realdev --airplane-model $R/epoch$e.onnx \
        --sources voc,wild/airplane --no-flip
done
python benchmarks/grabcut_band.py --model $R/epoch8.onnx --data data/airplane-dr-192 --every 4 \
    --threads 2 --bands 0.01,0.99 --relative
# Session 22: the first generator's views at 192 (the same instances and paths as data/airplane;
# the render keeps a 2-pixel margin, so some views sit one 4 % back-off step closer than at
# 128) and their mix with data/airplane-dr-192, for stage 2 at 192.
draco render --category airplane --instances 250 --views 50 --size 192x192 --seed 1 \
    --randomize none --out data/airplane-192 --workers 2
python scripts/mix_datasets.py data/airplane-mix-192 data/airplane-dr-192 data/airplane-192 \
    --prefixes dr,plain
# Session 23: session 9's stage 2 (runs/airplane-s2b above) exactly, at 192 from the stage 1
# at 192 (stops with the session; continue with the same command plus --resume).
R=runs/airplane-s2b-192
draco train --data data/airplane-mix-192 --out $R --stage nocs --init models/airplane-dr-s1-192.pt \
    --c3dpo models/airplane-c3dpo.pt --lr 5e-5 --lr-nocs 2e-3 --geo 0.2 --epochs 2 --seed 0 \
    --nocs-trains-encoder --threads 2 --checkpoint-every 400
# Its 128 twin (models/airplane-dr-s2.pt) with the shipped card's options, for the comparison.
mkdir -p runs/air-s2b-128
draco export models/airplane-dr-s2.pt -o runs/air-s2b-128/m.onnx --frame-data data/airplane-mix \
    --ransac-threshold 0.15 --flip --grabcut 0.01,0.99,relative
python benchmarks/real_photos.py --data ../shared/realdev --airplane-model runs/air-s2b-128/m.onnx \
    --sources voc,wild/airplane
for D in airplane airplane-mix; do
    draco evaluate --model runs/air-s2b-128/m.onnx --data data/$D --split val --align-split val \
        --every 4 --resamples 0 --flip --grabcut --out reports/val23/air-s2b-128-$D
done
# Session 24: the run above went on from its step-1,200 checkpoint to step 4,800 (the same
# command plus --resume), each epoch's checkpoint copied as above and measured as its 128 twin.
(for e in 1 2; do
   while ! grep -q "\"epoch\": $e," $R/metrics.jsonl 2>/dev/null; do sleep 15; done
   cp $R/checkpoint.pt $R/epoch$e.pt
 done) &
draco train --data data/airplane-mix-192 --out $R --stage nocs --init models/airplane-dr-s1-192.pt \
    --c3dpo models/airplane-c3dpo.pt --lr 5e-5 --lr-nocs 2e-3 --geo 0.2 --epochs 2 --seed 0 \
    --nocs-trains-encoder --threads 2 --checkpoint-every 400 --resume
for e in 1 2; do
    draco export $R/epoch$e.pt -o $R/m$e.onnx --frame-data data/airplane-mix-192 \
        --ransac-threshold 0.15 --flip --grabcut 0.01,0.99,relative
    python benchmarks/real_photos.py --data ../shared/realdev --airplane-model $R/m$e.onnx \
        --sources voc,wild/airplane
    for D in airplane-192 airplane-mix-192; do
        draco evaluate --model $R/m$e.onnx --data data/$D --split val --align-split val \
            --every 4 --resamples 0 --flip --grabcut --out reports/val24/air-s2b-192-e$e-$D
    done
done
# Session 25: is T_cano worse at 192? N_depth against GT NOCS on the first generator's val
# (GT read for this measurement only).
python benchmarks/tcano_accuracy.py --data data/airplane --c3dpo models/airplane-c3dpo.pt \
    --checkpoint models/airplane-dr-s1.pt --modes instance
python benchmarks/tcano_accuracy.py --data data/airplane-192 --c3dpo models/airplane-c3dpo.pt \
    --checkpoint models/airplane-dr-s1-192.pt --modes instance
# Session 32 (docs/RESULTS.md, "Session 32"): the crop pass on val for the airplane (not
# adopted: every candidate lowers the mask mean). data/airplane, airplane-dr and
# airplane-mix rendered as at the top of this file.
python benchmarks/real_photos.py --data ../shared/realdev --sources voc,wild/airplane --refine
for Z in 0 1.5 2.0; do
    mkdir -p runs/air-refz$Z
    draco export models/airplane.onnx -o runs/air-refz$Z/airplane.onnx --refine \
        --refine-min-zoom $Z
done
for X in shipped:models/airplane.onnx refz0:runs/air-refz0/airplane.onnx \
         refz1.5:runs/air-refz1.5/airplane.onnx refz2.0:runs/air-refz2.0/airplane.onnx; do
    for D in airplane airplane-mix; do
        draco evaluate --model ${X#*:} --data data/$D --split val --align-split val --every 4 \
            --resamples 0 --out reports/val32/air-${X%%:*}-$D
    done
done

# --- Session 33: the depth scale fitted on 800 airplanes (0.9920; not adopted) -------------
draco render --category airplane --instances 1000 --views 10 --size 128x128 --seed 7121 \
    --randomize none --out data/calib33-airplane --workers 2
draco render --category airplane --instances 125 --views 10 --size 128x128 --seed 7122 \
    --randomize none --out data/val33-airplane-plain --workers 2
draco render --category airplane --instances 125 --views 10 --size 128x128 --seed 7123 \
    --randomize framing,scene,background,occluders,camera --out data/val33-airplane-dr \
    --workers 2
mkdir -p runs/air-cal33
draco export models/airplane.onnx -o runs/air-cal33/airplane.onnx \
    --depth-calibration data/calib33-airplane --depth-calibration-split train     # 0.9920
for D in plain dr; do
    draco evaluate --model models/airplane.onnx --data data/val33-airplane-$D --split train \
        --align-split val --every 1 --resamples 0 --out reports/val33/airA-$D
    draco evaluate --model runs/air-cal33/airplane.onnx --data data/val33-airplane-$D \
        --split train --align-split val --every 1 --resamples 0 --out reports/val33/airB-$D
done

# --- Session 34: GrabCut at the photo's own resolution (max_side, window=large) ----------
# The rule first: logs/prereg34.md (docs/RESULTS.md, "Session 34"); the car's in
# export/reproduce_car.sh.
cut34() {    # DATA [OPTIONS]: the airplane's masks snapped on DATA's train split
    _d=$1; shift                              # not D: the callers' loop variable
    python benchmarks/grabcut_band.py --model airplane --data "$_d" --split train --every 1 \
        --bands 0.01,0.99 --relative-only "$@"
}
R="framing,scene,background,occluders,camera"
draco render --category airplane --instances 100 --views 5 --size 768x768 --seed 7126 \
    --randomize none --out data/val34-airplane-plain768 --workers 2
draco render --category airplane --instances 100 --views 5 --size 768x768 --seed 7127 \
    --randomize $R --out data/val34-airplane-dr768 --workers 2
for D in plain768 dr768; do
    cut34 data/val34-airplane-$D --max-sides 256,384,512,768
    cut34 data/val34-airplane-$D --max-sides 768 --window
done
draco export models/airplane.onnx -o models/airplane.onnx \
    --grabcut 0.01,0.99,relative,window=large,max_side=768
draco render --category airplane --instances 62 --views 4 --size 768x768 --seed 7130 \
    --randomize none --out data/eval34-airplane-plain768 --workers 2
draco render --category airplane --instances 62 --views 4 --size 768x768 --seed 7131 \
    --randomize $R --out data/eval34-airplane-dr768 --workers 2
for D in plain768 dr768; do
    cut34 data/eval34-airplane-$D --max-sides 256
    cut34 data/eval34-airplane-$D --max-sides 768 --window
done
