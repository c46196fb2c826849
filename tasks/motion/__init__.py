"""Paper §3.3: read BVH motions, rig the mesh, retarget the motion onto the rig."""
