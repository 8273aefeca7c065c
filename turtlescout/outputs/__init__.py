"""Outputs: map files, pictures, metrics."""
