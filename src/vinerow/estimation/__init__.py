"""vinerow.estimation."""
