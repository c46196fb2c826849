"""Paper §3.2: coarse shape, front-view cutting, skeleton-based thinning, vertex colours."""
