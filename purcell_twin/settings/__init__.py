"""Settings: parameters resolved from presets, files and options, and the input files a user gives."""
