"""trackkit.eval."""
