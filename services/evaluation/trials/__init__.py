"""Running evaluation trials: one trial in this process, several side by side, worker processes
and the pool that feeds them."""
