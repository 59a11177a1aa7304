#!/usr/bin/env bash
# Reproduce models/cpu-small: bootstrap data from the 45 HouseExpo renders, then train cpu-small.
# Usage: scripts/train_cpu_small.sh [DATA_DIR] [RUN_DIR] [extra train flags, e.g. --max-iters N]
set -euo pipefail
DATA=${1:-data/boot96}
RUN=${2:-runs/cpu-small}
shift $(( $# > 2 ? 2 : $# ))
cargo run --release -p gan --example bootstrap_data -- /work/shared/data/houseexpo/png "$DATA" 96 8 6 0
cargo run --release -p ganslam -- train --data "$DATA" --config configs/gan/cpu-small.json --out "$RUN" "$@"
mkdir -p models/cpu-small
cp "$RUN/generator.bpk" "$RUN/generator.json" models/cpu-small/
cp configs/gan/cpu-small.json models/cpu-small/config.json
