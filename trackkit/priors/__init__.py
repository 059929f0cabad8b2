"""trackkit.priors."""
