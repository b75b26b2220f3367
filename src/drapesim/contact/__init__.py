"""Contact: rigid tools as shapes at poses (shapes, surface_mesh), the fabric's contact
with them (tool) and between plies (plyply). The kernels are in drapesim.kernels."""
