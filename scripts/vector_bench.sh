#!/usr/bin/env bash
# Benchmarks of docs/benchmarks/vector.md: the vectoriser's floor on truth rasters, its speed on
# a 1,000 × 1,000 map, and the shipped cleaner's outputs vectorised on the no-pose-error and the
# every-error sets. Usage: scripts/vector_bench.sh [N_PLANS_FLOOR] [N_PLANS_CLEAN]
set -euo pipefail
cd "$(dirname "$0")/.."
PLANS=../shared/data/houseexpo-full/json.tar.gz
N_FLOOR=${1:-300}
N_CLEAN=${2:-10}
OUT=${OUT:-runs/vector-bench}
mkdir -p "$OUT"
cargo build --release --locked --bin ganslam -p floorplan --example vector_bench
BENCH=target/release/examples/vector_bench
for offset in -0.5 0; do
  OFFSET=$offset "$BENCH" truth "$PLANS" "$N_FLOOR" | tee "$OUT/floor_offset_$offset.txt"
done
"$BENCH" speed "$PLANS" | tee "$OUT/speed.txt"
for set in local:gan-slam-native256-local every:gan-slam-native256; do
  name=${set%%:*}; config=${set#*:}
  target/release/ganslam generate --plans "$PLANS" --split test --limit "$N_CLEAN" \
    --config "configs/generate/$config.json" --out "$OUT/data-$name"
  target/release/ganslam eval --model models/cpu-small/generator.bpk --data "$OUT/data-$name" \
    --out "$OUT/eval-$name" --no-fid --vector | tee "$OUT/eval-$name.txt"
done
