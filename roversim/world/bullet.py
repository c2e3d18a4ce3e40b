"""The PyBullet world: a headless physics client holding the ground and the rocks.

Always ``p.DIRECT`` with an explicit ``physicsClientId``, so several worlds can live in one
process. Only this package and the rover's body (``roversim.rover.body``) talk to PyBullet:
sensors, environments and benches ask a :class:`World` for ray hits, contacts and test bodies.

Static geometry is merged into concave triangle-mesh bodies, grouped by square tiles of
``TILE_M`` so that each body stays under PyBullet's per-shape limit of 131,072 vertices
(``B3_MAX_NUM_VERTICES``); a Surveyor VII field of 10,500 rocks builds in about a hundred bodies
instead of ten thousand. The meshes are exactly the triangles of ``scene.ply`` and of the ray-cast
sensor, so physics, sensing and ground truth share one geometry.

Gravity: Moon 1.62 m/s^2 (default), Mars 3.71 m/s^2, Earth 9.81 m/s^2.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from roversim.terrain.field import RockField
from roversim.world._pybullet import p

GRAVITY_MPS2 = {"moon": 1.62, "mars": 3.71, "earth": 9.81}
MAX_VERTICES_PER_SHAPE = 100_000
MAX_INDICES_PER_SHAPE = 400_000
RECAST_STEP_M = 1e-4  # how far past an ignored hit a ray starts again (:meth:`World.ray_hits`)
MAX_RECASTS = 16


@dataclass(frozen=True)
class Contact:
    """One contact point of a body with another (PyBullet ``getContactPoints``)."""

    other: int                 # the other body's id
    link: int                  # link index on the queried body (-1 = base)
    point_other: np.ndarray    # contact point on the other body, world frame (m)
    distance_m: float          # signed separation (negative = penetration)


@dataclass
class World:
    """A PyBullet client with the field's static geometry loaded."""

    client: int
    field: RockField
    gravity_mps2: float
    timestep_s: float
    ground_bodies: list[int] = field(default_factory=list)
    rock_bodies: list[int] = field(default_factory=list)
    scene: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # V, F, face owner

    @property
    def static_bodies(self) -> list[int]:
        return self.ground_bodies + self.rock_bodies

    def step(self, n: int = 1) -> None:
        for _ in range(n):
            p.stepSimulation(physicsClientId=self.client)

    def ray_test(self, origins: np.ndarray, ends: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Cast rays with ``rayTestBatch``: hit fraction (NaN for a miss) and body id per ray."""
        origins = np.asarray(origins, float)
        ends = np.asarray(ends, float)
        frac = np.full(len(origins), np.nan)
        body = np.full(len(origins), -1, dtype=np.int64)
        batch = p.MAX_RAY_INTERSECTION_BATCH_SIZE if hasattr(p, "MAX_RAY_INTERSECTION_BATCH_SIZE") else 16384
        batch = min(batch, 16384)
        for s in range(0, len(origins), batch):
            res = p.rayTestBatch(origins[s:s + batch].tolist(), ends[s:s + batch].tolist(),
                                 numThreads=1, physicsClientId=self.client)
            for k, r in enumerate(res):
                if r[0] >= 0:
                    frac[s + k] = r[2]
                    body[s + k] = r[0]
        return frac, body

    def ray_hits(self, origins: np.ndarray, ends: np.ndarray,
                 ignore_bodies: np.ndarray | None = None) -> np.ndarray:
        """Hit fraction along each segment ``origins -> ends`` (NaN: none), looking through the
        bodies ``ignore_bodies`` (e.g. the rover itself): a ray that hits one is cast again from
        just past the hit, at most ``MAX_RECASTS`` times (then it counts as seeing nothing)."""
        origins = np.asarray(origins, float)
        ends = np.asarray(ends, float)
        frac, body = self.ray_test(origins, ends)
        ignore = np.zeros(0, np.int64) if ignore_bodies is None else np.asarray(ignore_bodies, np.int64)
        if not len(ignore):
            return frac
        seg = ends - origins
        length = np.linalg.norm(seg, axis=1)
        start = np.zeros(len(origins))  # fraction where the current cast starts
        todo = np.flatnonzero(np.isin(body, ignore))
        for _ in range(MAX_RECASTS):
            if not len(todo):
                break
            hit_f = start[todo] + frac[todo] * (1.0 - start[todo])
            start[todo] = np.minimum(1.0, hit_f + RECAST_STEP_M / np.maximum(length[todo], 1e-12))
            o = origins[todo] + seg[todo] * start[todo, None]
            f2, b2 = self.ray_test(o, ends[todo])
            frac[todo] = f2
            again = np.isin(b2, ignore)
            todo = todo[again]
        frac[todo] = np.nan  # gave up: treat as seeing nothing
        moved = start > 0
        frac[moved] = start[moved] + frac[moved] * (1.0 - start[moved])
        return frac

    def contacts(self, body: int) -> list[Contact]:
        """The contact points of ``body`` after the last step (from the solver's manifolds)."""
        return [Contact(int(cp[2]), int(cp[3]), np.asarray(cp[6], float), float(cp[8]))
                for cp in p.getContactPoints(bodyA=body, physicsClientId=self.client)]

    def sort_overlapping_pairs(self) -> None:
        """Sort the broadphase's overlapping pairs, so that a world reused with a new body (an
        old one removed or reset) steps bit for bit like a freshly built one; without it the
        broadphase's history changes the solver's order (a reused episode drifts by about a
        millimetre in 4 s)."""
        p.setPhysicsEngineParameter(deterministicOverlappingPairs=1, physicsClientId=self.client)

    def add_sphere(self, radius_m: float, mass_kg: float, position: tuple[float, float, float]) -> int:
        """A dynamic sphere (a probe body for tests and benchmarks); returns its body id."""
        shape = p.createCollisionShape(p.GEOM_SPHERE, radius=float(radius_m), physicsClientId=self.client)
        return p.createMultiBody(float(mass_kg), shape, basePosition=[float(v) for v in position],
                                 physicsClientId=self.client)

    def add_box(self, half_extents_m: tuple[float, float, float],
                position: tuple[float, float, float]) -> int:
        """A static box (e.g. a flat rock slab in a test) with the rocks' friction; returns its
        body id. Call it before the rover is created if the rover should treat it as rock."""
        c = self.client
        shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=[float(v) for v in half_extents_m],
                                       physicsClientId=c)
        body = p.createMultiBody(0.0, shape, basePosition=[float(v) for v in position],
                                 physicsClientId=c)
        ref = self.static_bodies[0] if self.static_bodies else None
        if ref is not None:
            mu = p.getDynamicsInfo(ref, -1, physicsClientId=c)[1]
            p.changeDynamics(body, -1, lateralFriction=mu, physicsClientId=c)
        self.rock_bodies.append(body)
        return body

    def body_position(self, body: int) -> np.ndarray:
        """World position of a body's base (centre of mass), metres."""
        return np.asarray(p.getBasePositionAndOrientation(body, physicsClientId=self.client)[0], float)

    @property
    def connected(self) -> bool:
        return bool(p.isConnected(self.client))

    def close(self) -> None:
        if p.isConnected(self.client):
            p.disconnect(self.client)

    def __enter__(self) -> "World":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _static_mesh_bodies(client: int, V: np.ndarray, F: np.ndarray) -> list[int]:
    """Static concave mesh bodies for (V, F), split to respect PyBullet's per-shape limits."""
    bodies = []
    start = 0
    nf = len(F)
    max_f = MAX_INDICES_PER_SHAPE // 3
    while start < nf:
        stop = min(nf, start + max_f)
        while True:
            Fc = F[start:stop]
            used = np.unique(Fc)
            if len(used) <= MAX_VERTICES_PER_SHAPE or stop - start <= 1:
                break
            stop = start + (stop - start) // 2
        remap = np.full(int(used.max()) + 1, -1, dtype=np.int64)
        remap[used] = np.arange(len(used))
        shape = p.createCollisionShape(p.GEOM_MESH, vertices=V[used].tolist(),
                                       indices=remap[Fc].ravel().tolist(), physicsClientId=client)
        if shape < 0:
            raise RuntimeError("PyBullet refused a static mesh shape")
        bodies.append(p.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=shape,
                                        physicsClientId=client))
        start = stop
    return bodies


def _tile_groups(field: RockField, tile: float) -> dict[tuple[int, int], np.ndarray]:
    tx = np.floor(field.x / tile).astype(int)
    ty = np.floor(field.y / tile).astype(int)
    keys = tx * 100_003 + ty
    order = np.argsort(keys, kind="stable")
    groups: dict[tuple[int, int], np.ndarray] = {}
    uniq, starts = np.unique(keys[order], return_index=True)
    ends = list(starts[1:]) + [len(order)]
    for s, e in zip(starts, ends):
        i = order[s]
        groups[(int(tx[i]), int(ty[i]))] = order[s:e]
    return groups


# side of the square tiles the static rock meshes are grouped by: 10 m keeps a Surveyor VII
# tile (the densest site) well under PyBullet's 131,072-vertex per-shape limit while building
# about a hundred bodies for a 100 m field (formerly the key ``world.tile_m``, set only by callers
# passing the default through)
TILE_M = 10.0

def build_world(field: RockField, *, gravity_body: str = "moon", timestep_s: float = 1.0 / 120.0,
                tile_m: float = TILE_M, meshes: list[tuple[np.ndarray, np.ndarray]] | None = None,
                keep_scene: bool = True, per_rock: bool = False) -> World:
    """Connect a headless client and load ground and rocks as static collision bodies.

    ``per_rock``: one body per rock instead of merged tiles (the naive layout, kept as the
    benchmark's baseline)."""
    if gravity_body not in GRAVITY_MPS2:
        raise ValueError(f"unknown gravity_body {gravity_body!r}; allowed: "
                         + ", ".join(GRAVITY_MPS2))
    if not (isinstance(timestep_s, (int, float)) and 0.0 < timestep_s <= 1.0):
        raise ValueError(f"timestep_s must be a positive step of at most 1 s, got {timestep_s!r}")
    if meshes is not None and len(meshes) != len(field):
        raise ValueError(f"meshes must give one (V, F) per rock ({len(field)}), got {len(meshes)}")
    client = p.connect(p.DIRECT)
    try:
        g = GRAVITY_MPS2[gravity_body]
        p.setGravity(0.0, 0.0, -g, physicsClientId=client)
        p.setTimeStep(timestep_s, physicsClientId=client)
        world = World(client, field, g, timestep_s)
        meshes = field.rock_meshes() if meshes is None else meshes
        gV, gF = field.ground.mesh()
        if field.ground.is_flat:
            plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=client)
            world.ground_bodies.append(p.createMultiBody(0.0, plane, physicsClientId=client))
        else:
            world.ground_bodies += _static_mesh_bodies(client, gV, gF)
        groups = [np.array([i]) for i in range(len(field))] if per_rock else \
            _tile_groups(field, tile_m).values()
        for idx in groups:
            Vs, Fs, off = [], [], 0
            for i in idx:
                V, F = meshes[i]
                Vs.append(V)
                Fs.append(F + off)
                off += len(V)
            world.rock_bodies += _static_mesh_bodies(client, np.vstack(Vs), np.vstack(Fs))
        if keep_scene:
            world.scene = field.scene_mesh(meshes)
        return world
    except BaseException:
        p.disconnect(client)
        raise


def ray_hits_top(world: World, x: np.ndarray, y: np.ndarray, z_from: float = 50.0,
                 z_to: float = -50.0) -> np.ndarray:
    """Height of the first surface hit by vertical rays at (x, y) (NaN where nothing)."""
    o = np.column_stack([x, y, np.full(len(x), z_from)])
    e = np.column_stack([x, y, np.full(len(x), z_to)])
    frac, _ = world.ray_test(o, e)
    return z_from + frac * (z_to - z_from)


__all__ = ["Contact", "World", "build_world", "ray_hits_top", "GRAVITY_MPS2"]
