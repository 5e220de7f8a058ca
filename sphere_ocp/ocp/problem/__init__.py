"""The planning problem: its sections, its reference, and the parser of its file."""
