"""Readers and writers: GSD (configurations), CSV (tables), atomic file writes."""

from .atomic import atomic_write
from .gsd import read_packing, write_packing
from .tables import write_csv

__all__ = ["atomic_write", "read_packing", "write_csv", "write_packing"]
