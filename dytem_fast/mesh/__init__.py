"""Mesh excitation tables and their sources."""
from .table import MeshTable

__all__ = ["MeshTable"]
