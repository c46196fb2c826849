"""Array-in/array-out helpers every stage shares: images, frames, meshes, joints, scores, npz, weights."""
