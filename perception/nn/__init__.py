"""The networks: encoders, PointNet++, pair encodings, W-PoseNet, DenseFusion, the refiner."""
