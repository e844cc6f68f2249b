"""vinerow.control."""
