"""Particle kinds, shared by the Numba kernels, the driver, the output and the readers: the
``kind`` array of every particle set holds one of these (int8). Numba reads module-level ints as
compile-time constants, so a kernel's ``kind[j] == FLUID`` costs what a literal does."""

FLUID = 0  #: water
WALL = 1  #: fixed wall (boundary) particle
SLIDE = 2  #: particle of a rigid slide (moving boundary)

#: the kinds' names, as the VTK files' field data and the plots name them
KIND_NAMES = {FLUID: "fluid", WALL: "wall", SLIDE: "slide"}
