"""Walks: chaining half steps, results export, figures."""
