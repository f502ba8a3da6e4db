"""egoman-robot: from EgoMAN wrist-motion predictions to robot plans."""

__version__ = "0.1.0"
