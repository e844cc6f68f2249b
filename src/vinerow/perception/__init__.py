"""vinerow.perception."""
