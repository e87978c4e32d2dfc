"""Walking: the foothold walker, its compiled form, its corrections, walk specs, runs and metrics."""
