# bench/adversarial.py: a grid fine enough that fuse takes a few seconds
grid: {resolution: 0.02}
