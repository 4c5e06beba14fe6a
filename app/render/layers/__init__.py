"""The overlay layers, one module per theme; a new layer takes its own module and one line in
:mod:`app.render.registry`."""
