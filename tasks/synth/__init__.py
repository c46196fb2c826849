"""Synthetic training and evaluation data: procedural bipeds, sphere tracing, pen strokes on paper."""
