"""Off-screen rendering and video: observers of a run, never part of a world's step.

- :mod:`.video`: the video writer (codecs, validation up front, atomic write).
- :mod:`.overlay`: OpenCV overlays (time, polarization, elongation, motion-aligned box,
  target, fading trails) on any frame.
- :mod:`.topdown`: the top-down 2D renderer (point-agent world, thousands of agents).
- :mod:`.camera`: camera controllers (follow, fixed, topdown, chase) and projections.
- :mod:`.pybullet_camera`: PyBullet frames, eglRenderer plugin with TinyRenderer fallback.
- :mod:`.recorder`: rollout observers that render every k-th step; side-by-side videos.
- :mod:`.runs`: the whole jobs behind ``pssim render``.
"""
