"""Inverse sensor models: readings to log-odds evidence on grid cells."""
