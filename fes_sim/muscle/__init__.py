"""DEMAR skeletal muscle model (seed eq. 1-6): parameters, equations, compiled step."""

from fes_sim.muscle.model import MuscleSet
from fes_sim.muscle.params import muscle_params, MuscleParams, Variant

__all__ = ['MuscleParams', 'MuscleSet', 'Variant', 'muscle_params']
