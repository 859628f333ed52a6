"""The HTTP service on top of the ``worldgen`` library: ``app.main.create_app(settings)``."""
