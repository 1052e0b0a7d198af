"""Property and fuzz tests (hypothesis): damaged logs, odd configs, random command lines."""
