"""Shipped data: the default policy."""
