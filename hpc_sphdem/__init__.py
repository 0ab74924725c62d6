"""hpc_sphdem: SPH-DEM simulations of grains suspended in a viscous fluid, and campaigns of them."""
__version__ = "0.1.0"
