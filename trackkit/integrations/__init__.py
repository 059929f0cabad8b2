"""Bridges to other libraries' data types (optional extras; each module imports its package lazily)."""
