"""Learning rules rsl-rl-lib lacks, written as extensions of its algorithms."""
