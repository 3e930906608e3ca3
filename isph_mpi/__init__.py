"""isph_mpi: parallel incompressible SPH for landslide tsunamis."""
__version__ = "0.2.0"
