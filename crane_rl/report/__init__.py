"""Report: the paper's numbers, the verdicts on its claims, figures and 3-D replays."""
