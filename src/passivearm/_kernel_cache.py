"""Moved to :mod:`passivearm.kernels.cache` (this name stays importable)."""

from passivearm.kernels.cache import KERNEL_SOURCES, copy_with_globals, kernel_hash

__all__ = ["KERNEL_SOURCES", "copy_with_globals", "kernel_hash"]
