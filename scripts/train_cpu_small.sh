#!/usr/bin/env bash
# Reproduce models/cpu-small: 3,600 native-resolution 96-cell tiles from 300 train-split plans of
# the full HouseExpo archive (12 frontier agents each, all error models), then cpu-small training
# (1,200 iterations, ≈ 12 min on 2 cores).
# Usage: scripts/train_cpu_small.sh [DATA_DIR] [RUN_DIR] [extra train flags]
set -euo pipefail
DATA=${1:-data/tiles96}
RUN=${2:-runs/cpu-small}
shift $(( $# > 2 ? 2 : $# ))
PLANS=${PLANS:-../shared/data/houseexpo-full/json.tar.gz}
cargo build --release -p ganslam
G=target/release/ganslam
"$G" generate --plans "$PLANS" --split train --limit 300 \
    --config configs/generate/gan-slam-tiles96.json --out "$DATA"
"$G" train --data "$DATA" --config configs/gan/cpu-small.json --out "$RUN" "$@"
mkdir -p models/cpu-small
cp "$RUN/generator.bpk" "$RUN/generator.json" models/cpu-small/
cp configs/gan/cpu-small.json models/cpu-small/config.json
