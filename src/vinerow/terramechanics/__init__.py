"""vinerow.terramechanics."""
