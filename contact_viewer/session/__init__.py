"""One bag as one object: its reading, timebase, analysis, label file and tuning, Rerun-free."""
