"""Batched MuJoCo simulation: scenes, stepping, resets, sensors. The only module that knows the physics backend."""
