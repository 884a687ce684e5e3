"""The congviz desktop app (Qt through qtpy: PyQt5 by default, PySide6 with QT_API=pyside6; pyvistaqt). Entry point:
:func:`congviz.app.main.run_app`."""
