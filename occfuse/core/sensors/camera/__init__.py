"""The camera as a range sensor: geometry (eq. 1-7), colour profiles (eq. 11-13), visibility
along beams (eq. 14-15), the range model (eq. 16-17) and the per-image pipeline."""
