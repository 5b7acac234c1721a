"""From files to batches: windows (and their cache), batches, scenes, and the dataset registry."""
