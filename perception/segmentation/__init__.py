"""Semantic segmentation: masks from the image, as in the paper, with the renderer as oracle."""
