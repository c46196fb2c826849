"""Paper §3.4: the two stylisation U-Nets (U_texture, U_outline), their training, inference and encoding."""
