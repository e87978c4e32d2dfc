"""The corrector networks' forward pass as a kernel (restricted style: :mod:`crane_dynamics.kernels`), for
the walker's compiled loop; the numpy :class:`~crane_rl.learning.corrector.Corrector` is its reference."""
