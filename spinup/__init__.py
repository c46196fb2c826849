"""spinup: one drawing + a motion -> a 3D animation in the drawing's own style."""
