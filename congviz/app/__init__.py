"""The congviz desktop app (PyQt5 + pyvistaqt). Entry point: :func:`congviz.app.main.run_app`."""
