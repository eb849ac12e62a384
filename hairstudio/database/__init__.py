"""Hairstyles: the procedural generator (and, with issue 3, the database built from it)."""
