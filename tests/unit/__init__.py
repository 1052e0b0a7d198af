"""Pure functions and core models, fast."""
