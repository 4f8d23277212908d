"""traad: differentiable traffic simulation, from Python.

The C++ library's environments with Gymnasium's API (traad.RingEnv, traad.FigureEightEnv,
traad.LaneEnv and their vector versions, traad/envs.py) and its simulations with their exact
derivatives (traad.Simulation: step, step Jacobian, rollout gradients), and traad-sim scenario
files (traad.run_scenario). See docs/python.md.
"""
from ._traad import CollisionError, InvalidArgument, NumericalError
from ._traad import SimulationCore as Simulation
from .envs import (FigureEightEnv, FigureEightVectorEnv, LaneEnv, LaneVectorEnv, RingEnv, RingVectorEnv,
                   space_time_picture)
from .scenario import ScenarioError, run_scenario

__all__ = ["Simulation", "RingEnv", "FigureEightEnv", "LaneEnv", "RingVectorEnv", "FigureEightVectorEnv",
           "LaneVectorEnv", "space_time_picture", "run_scenario", "ScenarioError", "InvalidArgument", "CollisionError",
           "NumericalError"]

try:  # register with Gymnasium when it is installed: gymnasium.make("traad/Ring-v0")
    import gymnasium as _gym
except ImportError:
    _gym = None
if _gym is not None:
    for _name, _cls in (("Ring", "RingEnv"), ("FigureEight", "FigureEightEnv"), ("Lane", "LaneEnv")):
        _id = f"traad/{_name}-v0"
        if _id not in _gym.registry:
            _gym.register(id=_id, entry_point=f"traad.envs:{_cls}")
