"""Shipped suite files, loaded by name."""
