//! The scorecard's benchmark sets: one set per SLAM error plus the two headline sets, the
//! score each error is judged by, and the table `ganslam bench --what cleaning` writes.
use super::report::{CARD_KEYS, GroupSummary};

/// A benchmark set: its generator preset (in `configs/generate/`) and the scores its error is
/// judged by.
pub struct BenchSet {
    pub name: &'static str,
    pub preset: &'static str,
    pub what: &'static str,
    pub judged_by: &'static [&'static str],
}

/// The headline sets first, then one per error.
pub const SETS: [BenchSet; 8] = [
    BenchSet {
        name: "every error",
        preset: "gan-slam-native256.json",
        what: "all five SLAM errors and furniture",
        judged_by: &["leak", "false_walls", "wall_f1_2"],
    },
    BenchSet {
        name: "no pose errors",
        preset: "gan-slam-native256-local.json",
        what: "as every error, without odometry and heading drift",
        judged_by: &["leak", "false_walls", "wall_f1_2"],
    },
    BenchSet {
        name: "noise",
        preset: "eval-noise.json",
        what: "range noise, spurious and dropped returns",
        judged_by: &["wall_f1_1"],
    },
    BenchSet {
        name: "linear",
        preset: "eval-linear.json",
        what: "odometry scale and translation drift",
        judged_by: &["false_walls", "wall_f1_2"],
    },
    BenchSet {
        name: "angular",
        preset: "eval-angular.json",
        what: "heading drift, jumps, rotation random walk",
        judged_by: &["false_walls", "wall_f1_2"],
    },
    BenchSet {
        name: "incomplete",
        preset: "eval-incomplete.json",
        what: "exploration budgets only",
        judged_by: &["free_recall_hull"],
    },
    BenchSet {
        name: "accidental",
        preset: "eval-accidental.json",
        what: "glass that transmits rays",
        judged_by: &["leak"],
    },
    BenchSet {
        name: "clutter",
        preset: "eval-clutter.json",
        what: "furniture boxes",
        judged_by: &["false_walls"],
    },
];

/// Is a higher value of `key` better?
pub fn higher_is_better(key: &str) -> bool {
    !matches!(key, "false_walls" | "leak")
}

/// The share of the gap between the input and a perfect score that the output closes (1: a
/// perfect output, 0: no change, negative: worse); `None` when the input is already perfect.
pub fn gap_closed(key: &str, input: f64, output: f64) -> Option<f64> {
    let perfect = if higher_is_better(key) { 1.0 } else { 0.0 };
    let gap = perfect - input;
    (gap.abs() > 1e-12).then(|| (output - input) / gap)
}

/// The Markdown table of a model over the sets: every scorecard score as `input → output`,
/// and the gap each set's own scores close.
pub fn table(rows: &[(&BenchSet, GroupSummary)]) -> String {
    let mut s = String::from(
        "| set | n | wall F1 @1 | wall F1 @2 | false walls | leak | free recall (hull) | gap closed on its own score |\n\
         |---|---|---|---|---|---|---|---|\n",
    );
    for (set, g) in rows {
        let cells: Vec<String> = CARD_KEYS
            .iter()
            .map(|k| {
                let (i, o) = (
                    g.input.get(k).unwrap_or(f64::NAN),
                    g.output.get(k).unwrap_or(f64::NAN),
                );
                let cell = format!("{i:.3} → {o:.3}");
                if set.judged_by.contains(k) {
                    format!("**{cell}**")
                } else {
                    cell
                }
            })
            .collect();
        let gaps: Vec<String> = set
            .judged_by
            .iter()
            .map(|k| {
                let g = gap_closed(
                    k,
                    g.input.get(k).unwrap_or(0.0),
                    g.output.get(k).unwrap_or(0.0),
                );
                match g {
                    Some(v) => format!("{k} {:+.0} %", 100.0 * v),
                    None => format!("{k} already perfect"),
                }
            })
            .collect();
        s += &format!(
            "| {} | {} | {} | {} |\n",
            set.name,
            g.n,
            cells.join(" | "),
            gaps.join(", ")
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gap_closed_counts_towards_the_perfect_score() {
        assert_eq!(gap_closed("wall_f1_2", 0.5, 0.75), Some(0.5));
        assert_eq!(gap_closed("leak", 0.1, 0.05), Some(0.5));
        assert_eq!(gap_closed("leak", 0.1, 0.2), Some(-1.0));
        assert_eq!(gap_closed("false_walls", 0.0, 0.1), None);
    }

    #[test]
    fn every_set_names_real_scores() {
        for s in &SETS {
            assert!(!s.judged_by.is_empty());
            for k in s.judged_by {
                assert!(CARD_KEYS.contains(k), "{} judged by unknown {k}", s.name);
            }
        }
    }
}
