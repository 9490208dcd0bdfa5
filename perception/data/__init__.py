"""Data: the BOP format, rendering data sets, splits, instance crops and the pose data set."""
