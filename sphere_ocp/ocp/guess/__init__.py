"""Initial guesses, and the route around the zones and through the via-points."""
