"""The networks: colour and geometry encoders, PointNet++, pair encodings, W-PoseNet, DenseFusion, the refiner."""
