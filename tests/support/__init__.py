"""What the tests share: the repository's paths, the independent oracles (NumPy model,
Lagrange derivation), toy sweep points and a gcc-only PATH."""
