"""Helpers that know nothing of trees: errors and exit statuses, checked file I/O, JSON-safe values, throttled warnings, terminal-safe text."""
