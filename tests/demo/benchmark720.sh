#!/bin/bash
# The full 720-sentence demo-talker benchmark of docs/results.md, step by step: corpus, features, SW-DNN and
# frame-wise DNN (40 epochs at lr 0.1) beside the HMMI, evaluate, Figure 1 and Table 1 (5 epochs a cell, two cells at
# once at one thread each).
# Every step resumes (the corpus, the trainings and the experiments' cells checkpoint), and one whose output
# exists is skipped, so the script can be run again after a stop. Usage: tests/demo/benchmark720.sh WORK
# Run from the repository root with nohup; every step logs to WORK/logs/STEP.log, times to WORK/logs/pipeline.log.
set -euo pipefail
WORK=$1; C=$WORK/harvard720; M=$WORK/models  # the corpus folder names the figures
PY=${PY:-.venv/bin/python}
mkdir -p "$M"
source "$(dirname "$0")/../steps.sh"

[ -f "$C/corpus.json" ] || timed corpus $PY -m synthesis corpus build "$C" --workers 2
[ -f "$C/features.json" ] || timed features $PY -m synthesis features "$C" --workers 2

train_dnn() {  # NAME VISUAL_WINDOW
  [ -f "$M/$1.pt" ] || timed "train-$1" env OMP_NUM_THREADS=1 $PY -m synthesis train swdnn "$C" --out "$M/$1.pt" \
      --visual-window "$2" --epochs 40 --lr 0.1
}
train_dnn swdnn 3 & P1=$!
train_dnn framewise 1 & P2=$!
[ -f "$M/hmmi.pt" ] || timed train-hmmi env OMP_NUM_THREADS=1 $PY -m synthesis train hmmi "$C" --out "$M/hmmi.pt"
wait $P1 $P2
for m in swdnn framewise hmmi; do [ -f "$M/$m.pt" ] || { stamp "no $m model: see $WORK/logs"; exit 1; }; done

[ -f "$WORK/eval/table2.csv" ] || timed evaluate $PY -m synthesis evaluate "$C" --model SW-DNN="$M/swdnn.pt" \
    --model HMMI="$M/hmmi.pt" --framewise "$M/framewise.pt" --out "$WORK/eval"
timed figure1 $PY -m synthesis experiment mfcc "$C" --epochs 5 --lr 0.1 --workers 2
timed table1 $PY -m synthesis experiment windows "$C" --epochs 5 --lr 0.1 --workers 2
stamp "benchmark finished"
