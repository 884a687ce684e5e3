"""Pure numpy/scipy geometry core of congviz (imports neither Qt nor VTK)."""
