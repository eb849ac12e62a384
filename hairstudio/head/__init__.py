"""The reference head and its scalp, and user heads."""

from hairstudio.head.model import HeadModel

__all__ = ["HeadModel"]
