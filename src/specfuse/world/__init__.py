"""The simulated world: sea state, vessel motion, wind, and the deck's sensors."""

from specfuse.world.build import World, build_world

__all__ = ["World", "build_world"]
