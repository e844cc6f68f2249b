"""vinerow.ros."""
