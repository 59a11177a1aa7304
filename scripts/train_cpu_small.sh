#!/usr/bin/env bash
# Reproduce models/cpu-small: 3,600 native-resolution 96-cell tiles from 300 train-split plans of
# the full HouseExpo archive (12 frontier agents each; sensor noise, glass, furniture and partial
# views, no pose drift, so the registered target is exact), then cpu-small training (18,000
# supervised warm-up iterations, then 3,600 with CUT's losses; ≈ 40 min on 2 cores).
# Usage: scripts/train_cpu_small.sh [DATA_DIR] [RUN_DIR] [extra train flags]
set -euo pipefail
DATA=${1:-data/tiles96-local}
RUN=${2:-runs/cpu-small}
shift $(( $# > 2 ? 2 : $# ))
PLANS=${PLANS:-../shared/data/houseexpo-full/json.tar.gz}
cargo build --release -p ganslam
G=target/release/ganslam
"$G" generate --plans "$PLANS" --split train --limit 300 \
    --config configs/generate/gan-slam-tiles96-local.json --out "$DATA"
"$G" train --data "$DATA" --config configs/gan/cpu-small.json --out "$RUN" "$@"
mkdir -p models/cpu-small
cp "$RUN/generator.bpk" "$RUN/generator.json" models/cpu-small/
cp configs/gan/cpu-small.json models/cpu-small/config.json
