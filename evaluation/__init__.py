"""Evaluation on top of the core: validation on physics, rendering and video, the demo."""
