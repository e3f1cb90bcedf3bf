"""Node types a cell adds to bt-runtime from its own package (examples/05_plugin_package)."""
