"""vinerow.vehicle."""
