"""Bag replay, tables and plots; starts no node."""
