"""The PyBullet world (headless): static scene geometry, gravity, stepping, ray queries."""

from roversim.world.bullet import GRAVITY_MPS2, Contact, World, build_world, ray_hits_top

__all__ = ["GRAVITY_MPS2", "Contact", "World", "build_world", "ray_hits_top"]
