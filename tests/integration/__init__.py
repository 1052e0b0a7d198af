"""File formats, stages and several modules together, on files in ``tmp_path``."""
