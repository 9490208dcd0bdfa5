"""Training: the loop both trainers share, the pose trainer, losses, DDP, run bookkeeping."""
