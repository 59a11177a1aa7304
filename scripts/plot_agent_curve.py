#!/usr/bin/env python3
"""Training curve of `ganslam train-agent`: mean 200-step coverage and return per update.

usage: python3 scripts/plot_agent_curve.py AGENT_DIR/train.jsonl OUT.png
(needs matplotlib: `pip install matplotlib`; a helper for the README, not part of the product)
"""
import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def smooth(v, k=10):
    out = []
    for i in range(len(v)):
        w = v[max(0, i - k + 1) : i + 1]
        out.append(sum(w) / len(w))
    return out


def main():
    rows = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
    steps = [r["steps"] / 1e6 for r in rows]
    cov = [r["mean_coverage"] for r in rows]
    ent = [r["loss"]["entropy"] for r in rows]
    fig, ax = plt.subplots(figsize=(7, 3.2), dpi=110)
    ax.plot(steps, cov, color="#9ecae1", lw=0.8, label="per update (8 episodes)")
    ax.plot(steps, smooth(cov), color="#08519c", lw=2, label="moving mean of 10 updates")
    ax.set_xlabel("environment steps (millions)")
    ax.set_ylabel("coverage after 200 steps")
    ax.set_ylim(0, 1)
    ax.grid(alpha=0.3)
    ax2 = ax.twinx()
    ax2.plot(steps, ent, color="#e6550d", lw=1, alpha=0.7, label="policy entropy (nats)")
    ax2.set_ylabel("entropy", color="#e6550d")
    ax2.set_ylim(0, 1.2)
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(sys.argv[2])


if __name__ == "__main__":
    main()
