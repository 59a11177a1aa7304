//! Exploration policies (random, frontier, learned) and the paired-dataset generator.
