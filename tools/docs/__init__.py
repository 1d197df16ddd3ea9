"""Docs generators: each writes a docs/ page (or its figures) from the code it describes."""
