"""trackkit: classical tracking-by-detection with a batched NumPy core."""
__version__ = "0.1.0"
