"""vinerow.sim."""
