"""trackkit.trackers."""
