"""Texture atlas baking: texel rasterization, visibility, masked photo blending, gutter fill."""
