"""Evaluation: metrics, flicker, benchmark tables, the HTML report."""
