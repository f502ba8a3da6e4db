"""Command-line entry points: `egoman-robot <command>`."""
