"""View generation: the generator protocol, render / images / diffusers backends, inpainting, the progressive loop."""
