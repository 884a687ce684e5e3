"""Scene layer: PyVista objects built from the numpy core (no Qt)."""
