"""The Blender boundary: the only modules that import bpy."""
