"""The caption text every figure shares: what differs from the paper's own setup."""

DIFFERS = (
    "Differs from the paper: the coarse shape is silhouette inflation on the CPU, not Wonder3D + "
    "Instant-NSR; rigging is offline (2D joints lifted to 3D, Blender bone heat), not Mixamo; the "
    "stylisation U-Nets run at this project's CPU settings (the job's preset), not the authors' GPU "
    "schedule; the drawings are the bundled AnimatedDrawings examples and the motions are bundled "
    "BVH files, not the paper's test set."
)


def caption(mirrors: str, shows: str, inputs: str) -> str:
    """Return a figure's Markdown caption: which paper figure, what it shows, on what, what differs."""
    return f"**Mirrors:** {mirrors}\n\n{shows}\n\n**Inputs:** {inputs}\n\n{DIFFERS}\n"
