//! Map metrics (IoU, precision/recall, wall boundary F1). Filled in by the foundation work.
