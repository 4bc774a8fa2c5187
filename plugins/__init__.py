"""Shipped plugins, registered explicitly (like any third-party plugin, but not by entry point)."""

SHIPPED: tuple[str, ...] = ()
