"""The zenoh bus: one session per process, the project's key expressions, and the versioned JSON message schema."""
