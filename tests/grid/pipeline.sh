#!/bin/bash
# The paper's method on a real-talker corpus (GRID s1), step by step; each step skipped when its output exists,
# so the script resumes. Usage: grid-pipeline.sh CORPUS WORK EPOCHS [PATIENCE]
#   CORPUS: an imported corpus (corpus.json, utterances); WORK: models, evaluation, bundle, logs.
# Run from the repository root with nohup; every step logs to WORK/logs/STEP.log.
set -euo pipefail
CORPUS=$1; WORK=$2; EPOCHS=${3:-40}; PATIENCE=${4:-8}
PY=${PY:-.venv/bin/python}
mkdir -p "$WORK/models"
source "$(dirname "$0")/../steps.sh"

[ -f "$CORPUS/features.json" ] && [ "$(find "$CORPUS" -name visual.npy | wc -l)" -ge "$(python3 -c "import json,sys; s=json.load(open('$CORPUS/corpus.json'))['split']; print(sum(map(len, s.values())))")" ] \
  || timed features $PY -m synthesis features "$CORPUS" --workers 2
timed aam-report $PY -m synthesis features "$CORPUS" --report

# SW-DNN (3-frame visual window = 120 ms at 25 fps) and the frame-wise DNN side by side, one thread each
train_dnn() {  # NAME VISUAL_WINDOW
  [ -f "$WORK/models/$1.pt" ] && return 0
  local t0=$SECONDS; stamp "start train $1"
  OMP_NUM_THREADS=2 $PY -m synthesis train swdnn "$CORPUS" --out "$WORK/models/$1.pt" --visual-window "$2" \
      --lr 0.1 --epochs "$EPOCHS" --patience "$PATIENCE" > "$WORK/logs/train-$1.log" 2>&1
  stamp "done train $1 in $((SECONDS - t0)) s"
}
train_hmmi() {
  [ -f "$WORK/models/hmmi.pt" ] || timed train-hmmi env OMP_NUM_THREADS=1 $PY -m synthesis train hmmi "$CORPUS" --out "$WORK/models/hmmi.pt"
}
train_dnn swdnn 3 & P1=$!
train_dnn framewise 1 & P2=$!
train_hmmi & P3=$!
wait $P1 $P2 $P3
for m in swdnn framewise hmmi; do [ -f "$WORK/models/$m.pt" ] || { stamp "no $m model: see $WORK/logs"; exit 1; }; done
[ -f "$WORK/import-report.txt" ] || timed import-report $PY -m synthesis corpus import-report "$CORPUS" --reference ${GRID_ALIGN:-../shared/data/grid-s1/align}
cp "$WORK/logs/import-report.log" "$WORK/import-report.txt"

[ -f "$WORK/eval/table2.csv" ] || timed evaluate $PY -m synthesis evaluate "$CORPUS" --model SW-DNN="$WORK/models/swdnn.pt" \
    --model HMMI="$WORK/models/hmmi.pt" --framewise "$WORK/models/framewise.pt" --out "$WORK/eval"
[ -f "$WORK/faces/faces.csv" ] || timed faces $PY -m synthesis experiment faces "$CORPUS" --model SW-DNN="$WORK/models/swdnn.pt" \
    --model HMMI="$WORK/models/hmmi.pt" --model "frame-wise DNN=$WORK/models/framewise.pt" --out "$WORK/faces"
[ -f "$WORK/study.zip" ] || timed bundle $PY -m synthesis bundle "$CORPUS" --model SW-DNN="$WORK/models/swdnn.pt" \
    --model HMMI="$WORK/models/hmmi.pt" --out "$WORK/study.zip" --workers 2

# the platform imports the bundle (a temporary DATA_DIR, SQLite)
SITE=$(mktemp -d)
timed site-import bash -c "DATA_DIR=$SITE $PY manage.py migrate -v 0 && DATA_DIR=$SITE $PY manage.py import_sentence_set $WORK/study.zip --study grid-s1 --open"
stamp "site import: $(tail -1 $WORK/logs/site-import.log)"

# a contact sheet of one test sentence: recorded against rendered GT, SW-DNN, HMMI (all over its own frames)
timed contact $PY tests/grid/contact.py "$CORPUS" "$WORK" ${CONTACT_UTT:-}
stamp "pipeline finished"
