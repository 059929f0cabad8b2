"""trackkit.fusion."""
