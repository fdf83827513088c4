"""The learners and the algorithm registry. Importing this package imports no torch (``registry`` is plain data)."""
