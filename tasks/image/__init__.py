"""Paper §3 and §3.1: prepare the drawing (crop, mask, joints), detect its contour lines, inpaint them."""
