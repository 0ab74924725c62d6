"""Scene registry: name -> module/class with PARAMS (a config Section), optional DEFAULTS and
check(cfg), and build(cfg) -> scenes.base.Scene."""
from hpc_sphdem.scenes.channel import couette, poiseuille
from hpc_sphdem.scenes.hydrostatic import hydrostatic

SCENES = {
    "couette": couette,
    "poiseuille": poiseuille,
    "hydrostatic": hydrostatic,
}
