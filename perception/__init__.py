"""Perception: BOP data, W-PoseNet and its refiner, training, evaluation, the inference API."""
