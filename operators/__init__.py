"""Operators: one module per user action; each is thin and calls the core."""
