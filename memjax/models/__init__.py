"""Model-level variants of the paper's example systems."""
