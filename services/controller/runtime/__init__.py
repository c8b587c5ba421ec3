"""The realtime runtime of the 1 kHz loop: pacing, the loop thread, OS counters, run figures and
the queue that brings commands onto the loop thread."""
