"""The console's panels: one module per tab, each building its widgets with their callbacks
beside them (viser's examples' style) and reading only the session's public interface."""
