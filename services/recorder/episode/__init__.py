"""One episode between its start and end events: its streams in memory, its camera frames as RGB
and its 100 Hz rows."""
