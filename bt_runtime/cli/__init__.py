"""The `bt-runtime` command: its sub-commands, shared argument types and presets."""
