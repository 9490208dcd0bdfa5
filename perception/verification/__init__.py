"""Pose verification: hypotheses (a start pose, its geometric near-symmetries, ICP's coarse
starts) polished by ICP and scored against the image by depth, silhouette and colour."""
