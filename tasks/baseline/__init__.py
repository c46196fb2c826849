"""Baselines the paper compares against, rebuilt from the same inputs (§4.2): the 2D ARAP animation
of AnimatedDrawings (Smith et al. 2023). Stages never import this package; figures do."""
