"""Observation terms written once, as array code that numpy (the evaluator) and torch (the env) both run."""
