#!/usr/bin/env bash
# Every population of the three generators, diagnosed, scored and calibrated: the figures of
# docs/benchmarks.md ("Populations of three generators", "What the verdicts must show",
# "Calibration of the confidence") and the README's verdict row. `make bench-populations` runs
# it; sizes and the seed are variables (the defaults are the documented run: about 50 min of
# 2 cores). A rerun reuses the cases and results already in DIR.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
DIR=${POPULATIONS_DIR:-/tmp/sidebands-populations}
SEED=${SEED:-2026}
WORKERS=${WORKERS:-2}
SCALE=${SCALE:-1}   # 0.25 for a quick look
export OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
start=$(date +%s)
n() { python3 -c "print(max(4, round($1 * $SCALE)))"; }
# name generator population count relations
POPULATIONS=(
  "blind-tach blind tach-healthy $(n 40) no-tachometer"
  "blind-pairs blind baseline-pairs $(n 40) no-tachometer"
  "blind-held blind held $(n 60) no-tachometer"
  "blind-strong blind strong $(n 130) no-tachometer"
  "blind-mixed blind mixed $(n 200) all"
  "ind-mixed independent mixed $(n 240) no-tachometer"
  "ind-strong independent strong $(n 130) no-tachometer"
  "own-mixed own mixed $(n 150) no-tachometer"
  "own-strong own strong $(n 130) no-tachometer"
  "own-held own held $(n 40) no-tachometer"
)
dirs=()
for p in "${POPULATIONS[@]}"; do
  read -r name gen pop count rel <<<"$p"
  out="$DIR/$name-$SEED-$count"
  [ -f "$out/population.json" ] || \
    $PY bench/populations.py make --generator "$gen" --population "$pop" --seed "$SEED" \
      --count "$count" --workers "$WORKERS" -o "$out"
  $PY bench/populations.py run "$out" --workers "$WORKERS" --relations "$rel"
  dirs+=("$out")
done
# The calibration: fitted on every population but the blind mixed one, checked on that one
# (docs/benchmarks.md, "Calibration of the confidence", says why the blind's others are fitted).
fit=()
for d in "${dirs[@]}"; do case "$d" in *blind-mixed*) check="$d" ;; *) fit+=("$d") ;; esac; done
$PY bench/calibrate.py --fit "${fit[@]}" --check "$check" --write-docs
$PY bench/populations.py score "${dirs[@]}" --write-docs
echo "bench-populations: $(( $(date +%s) - start )) s in total"
