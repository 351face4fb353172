"""Benchmarks the project ships: accuracy against tolerance and cost (accuracy), scale (scale)."""
