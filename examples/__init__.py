"""Worked examples of your own methods in the testbed (docs/plugins.md)."""
