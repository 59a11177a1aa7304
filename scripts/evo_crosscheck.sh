#!/usr/bin/env bash
# Cross-check `ganslam eval-slam` against evo (PyPI) on the same TUM files: ATE after SE(2)/SE(3)
# Umeyama alignment (z = 0, so both are the same) — rmse, mean, median, std, max.
# Usage: scripts/evo_crosscheck.sh EST.tum REF.tum   (default: map the bundled Intel piece)
set -euo pipefail
cd "$(dirname "$0")/.."
GANSLAM=${GANSLAM:-target/release/ganslam}
work=$(mktemp -d)
if [ $# -ge 2 ]; then
  est=$1; ref=$2
else
  "$GANSLAM" map slam/data/intel_head150.gfs.log --config configs/slam/carmen.json \
      --out "$work/map" --add-odometry-noise
  est=$work/map/trajectory.tum
  # The log's corrected poses as a TUM reference.
  awk '$1=="FLASER"{n=$2; x=$(3+n); y=$(4+n); t=$(5+n); ts=$(9+n);
       printf "%s %s %s 0 0 0 %.9f %.9f\n", ts, x, y, sin(t/2), cos(t/2)}' \
      slam/data/intel_head150.gfs.log > "$work/ref.tum"
  ref=$work/ref.tum
fi
python3 -m venv "$work/venv" >/dev/null
"$work/venv/bin/pip" install -q evo >/dev/null
echo "== ganslam eval-slam"
"$GANSLAM" eval-slam --trajectory "$est" --reference "$ref" --tolerance 0.006
echo "== evo_ape (align, no scale)"
"$work/venv/bin/evo_ape" tum "$ref" "$est" -a --t_max_diff 0.006 | grep -E 'max|mean|median|rmse|std'
