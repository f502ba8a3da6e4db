"""EgoMAN data: typed predictions, the format's constants and layouts, readers of the official
files, training records, camera models."""
