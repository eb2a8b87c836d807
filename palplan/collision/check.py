"""The hot loop: is a configuration collision-free (with margin) in a scene; and the clearances."""

from __future__ import annotations

import fcl
import numpy as np

from palplan.cellfile.pattern import BoxTask
from palplan.collision.world import CollisionWorld, Scene

_REQUEST = fcl.CollisionRequest()
_DIST_REQUEST = fcl.DistanceRequest(enable_signed_distance=True)


class SceneChecker:
    """Collision queries of one world (one inflation) in one scene."""

    def __init__(self, world: CollisionWorld, scene: Scene, tasks: list[BoxTask], include_self: bool = True) -> None:
        self.world = world
        self.scene = scene
        self.obstacles = world.obstacles(scene, tasks)
        self.moving = world.moving_bodies(scene)
        touching: dict[str, set[str]] = {}
        for body, obstacle in scene.touching:
            touching.setdefault(body, set()).add(obstacle)
        self.env_manager = fcl.DynamicAABBTreeCollisionManager()
        self.env_manager.registerObjects(list(self.obstacles.values()))
        self.env_manager.setup()
        plain = [obj for name in self.moving if name not in touching for _, obj in world.bodies[name]]
        self.robot_manager = fcl.DynamicAABBTreeCollisionManager()
        self.robot_manager.registerObjects(plain)
        self.robot_manager.setup()
        # bodies with an allowed touch are checked one by one against the rest
        self.special = [(obj, [o for n, o in self.obstacles.items() if n not in allowed])
                        for name, allowed in touching.items() if name in self.moving
                        for _, obj in world.bodies[name]]
        present = set(self.moving) | world.fixed_links
        self.self_pairs = [(a, b) for a, b in world.self_pairs if a in present and b in present] if include_self else []
        self.self_objects = [(oa, ob) for a, b in self.self_pairs
                             for _, oa in world.self_bodies[a] for _, ob in world.self_bodies[b]]
        self.calls = 0

    def valid(self, q: np.ndarray) -> bool:
        """True when no robot body comes within the world's inflation of an obstacle or of itself."""
        self.calls += 1
        self.world.place(q, self.moving, with_self=bool(self.self_objects))
        self.robot_manager.update()
        data = fcl.CollisionData(request=_REQUEST)
        self.robot_manager.collide(self.env_manager, data, fcl.defaultCollisionCallback)
        if data.result.is_collision:
            return False
        for obj, others in self.special:
            for other in others:
                if fcl.collide(obj, other, _REQUEST, fcl.CollisionResult()):
                    return False
        for oa, ob in self.self_objects:
            if fcl.collide(oa, ob, _REQUEST, fcl.CollisionResult()):
                return False
        return True

    def clearances(self, q: np.ndarray) -> list[tuple[str, str, float]]:
        """(robot body, obstacle or body, signed distance) for every checked pair at q (m)."""
        self.world.place(q, self.moving, with_self=bool(self.self_objects))
        allowed = {}
        for body, obstacle in self.scene.touching:
            allowed.setdefault(body, set()).add(obstacle)
        out: list[tuple[str, str, float]] = []
        for name in self.moving:
            for _, obj in self.world.bodies[name]:
                for obstacle_name, other in self.obstacles.items():
                    if obstacle_name in allowed.get(name, ()):
                        continue
                    d = fcl.distance(obj, other, _DIST_REQUEST, fcl.DistanceResult())
                    out.append((name, obstacle_name, float(d)))
        for a, b in self.self_pairs:
            for _, oa in self.world.self_bodies[a]:
                for _, ob in self.world.self_bodies[b]:
                    d = fcl.distance(oa, ob, _DIST_REQUEST, fcl.DistanceResult())
                    out.append((a, b, float(d)))
        return out
