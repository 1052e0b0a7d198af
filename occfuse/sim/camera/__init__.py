"""The simulator's camera: a monocular colour camera on the robot, looking at a flat floor.

Modules: :mod:`~occfuse.sim.camera.model` (the optics: distortion, projection, the
``plumb_bob`` fit), :mod:`~occfuse.sim.camera.render` (frames of the world: floor texture,
faces, exposure) and :mod:`~occfuse.sim.camera.pattern` (the calibration pattern, Fig. 2,
and the true parameters).

Conventions
-----------
- World frame ``map``, REP-103 (x forward, y left, z up); a robot pose is ``(x, y, yaw)``
  (a :class:`~occfuse.types.Pose2D` or any 3-sequence). The camera sits on ``base_link`` at
  ``spec.mount`` (x, y; ``z`` is its height h above the floor; ``yaw`` is the camera yaw α
  relative to the robot), pitched down by θ = ``spec.pitch_deg``, with no roll.
- Camera optical frame: z along the viewing direction, x right, y down (as ``/tf_static``).
  Ideal pinhole pixel: ``u_i = fx Xc/Zc + cx``, ``v_i = fy Yc/Zc + cy``; ``cx, cy`` default to
  ``((width-1)/2, (height-1)/2)``. Pixel ``(u, v)`` = (column, row) is the pixel's *centre*, the
  OpenCV convention; the image covers ``[-0.5, width-0.5] x [-0.5, height-0.5]``.
- Distortion: the paper's eq. 1-3 in the *undistorting* direction. An observed pixel (u, v) has
  ``d = (u-uc)^2 + (v-vc)^2`` and corrected coordinates ``u' = (u-uc)(1 + p1 d + p2 d^2 + p3 d^3)``
  (same for v'); it shows the ideal pixel ``(uc + u', vc + v')``. ``uc, vc`` default to the image
  centre. Radially, an observed radius r shows the ideal radius ``g(r) = r(1 + p1 r^2 + ...)``;
  ``p1 > 0`` is *barrel* distortion (g(r) > r: the image is compressed towards its edges), and
  ``p1 < 0`` pincushion. :class:`~occfuse.sim.camera.model.CameraModel` requires g to be monotone
  on the image.

Rendering draws the ideal pinhole image on a canvas large enough for the ideal coordinates of
every output pixel, then resamples it once with ``cv2.remap`` through maps computed from eq. 1-3
in the constructor. Projection inverts eq. 1-3 radially by safeguarded Newton iteration.
:func:`~occfuse.sim.camera.pattern.calibration_truth` derives the paper's floor parameters
(eq. 4-7) from this geometry.
"""
