"""Shipped plugins."""
