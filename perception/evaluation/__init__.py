"""Evaluation: pose errors and accuracy summaries, evaluating estimators, the results report."""
