"""Closed loop: RL on the walk itself, a batched TorchRL env of walks and the residual trainer."""
