"""Solving a transcription: IPOPT options, the free horizon, mesh refinement, the
certificate and the result."""
