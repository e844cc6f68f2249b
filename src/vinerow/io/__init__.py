"""vinerow.io."""
