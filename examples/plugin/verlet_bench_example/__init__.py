"""An example verlet-bench plug-in: the engine `PbdEngine` (position-based dynamics:
symplectic Euler with Gauss-Seidel distance projection) and the scenario `DUMBBELL` (two
point masses on a rigid rod, thrown spinning)."""

__version__ = "0.1.0"
