"""Paper §3.4 and §4.1: flat renders (F, G_mask, G_pos, G_edge) of the rest pose and of each clip."""
