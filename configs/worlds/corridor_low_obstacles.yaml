# Third building, "low obstacles": around and between the store's tray (12 cm) and crate
# (25 cm), both lower than the laser's scan plane.
extends: corridor.yaml
name: corridor_low_obstacles
robot:
  start: [6.1, 2.75, 0.0]
  waypoints: [[8.8, 2.75], [9.1, 3.5], [9.1, 4.85], [7.8, 5.0], [6.2, 4.6], [6.1, 3.2], [7.7, 3.2], [7.75, 4.7], [6.6, 4.8], [6.4, 4.0]]
