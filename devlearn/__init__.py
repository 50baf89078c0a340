"""devlearn: the developmental learner of Wu et al. 2017, on any robot behind ``robot_hal``."""

from devlearn.numerics import pin as _pin_numerics

_pin_numerics()  # before anything of devlearn loads NumPy: the same seed, the same figures on any machine
