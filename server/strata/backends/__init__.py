"""Swappable model adapters: the offline `procedural` backends and, later, learned-model backends."""
