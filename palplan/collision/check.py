"""The hot loop: is a configuration collision-free (with margin) in a scene; and the clearances."""

from __future__ import annotations

import math

import coal
import fcl
import numpy as np

from palplan.cellfile.pattern import BoxTask
from palplan.collision.world import CollisionWorld, Scene, scene_shift_obstacles

_REQUEST = fcl.CollisionRequest()
_DIST_REQUEST = fcl.DistanceRequest(enable_signed_distance=True)


Cylinder = tuple[np.ndarray, float]  # a cylinder primitive's size (radius, radius, length) and its inflation


Shape = tuple[str, np.ndarray, float]  # a primitive's kind, its size (as fcl_geometry takes it) and its inflation


def pair_distance(first: fcl.CollisionObject, second: fcl.CollisionObject,
                  cylinders: tuple[Cylinder, Cylinder] | None = None,
                  shapes: tuple[Shape, Shape] | None = None) -> float:
    """Signed distance of two placed objects; `cylinders` when both are. FCL's (GJK, libccd) can
    read two cylinders millimetres too far apart where they lie nearly parallel, so for two
    cylinders coal's distance is a second opinion and the lesser counts; FCL's other pairs agree
    with coal's. With `shapes`, two objects that overlap are measured by coal alone: libccd's
    penetration depth aborts the process on some nearly coincident boxes."""
    if shapes is not None and fcl.collide(first, second, _REQUEST, fcl.CollisionResult()):
        return float(coal.distance(*_coal_shape(first, shapes[0]), *_coal_shape(second, shapes[1]),
                                   coal.DistanceRequest(), coal.DistanceResult()))
    distance = float(fcl.distance(first, second, _DIST_REQUEST, fcl.DistanceResult()))
    if distance <= 0.0 or cylinders is None:
        return distance
    second_opinion = coal.distance(*_coal_shape(first, ("cylinder", *cylinders[0])),
                                   *_coal_shape(second, ("cylinder", *cylinders[1])),
                                   coal.DistanceRequest(), coal.DistanceResult())
    return min(distance, float(second_opinion))


def _coal_shape(obj: fcl.CollisionObject, shape: Shape) -> tuple:
    """coal's geometry and placement of a placed fcl object, inflated as fcl_geometry does it."""
    kind, size, grown = shape
    if kind == "box":
        geometry = coal.Box(*(np.asarray(size, dtype=float) + 2.0 * grown))
    elif kind == "cylinder":
        geometry = coal.Cylinder(float(size[0]) + grown, float(size[2]) + 2.0 * grown)
    else:
        geometry = coal.Sphere(float(size[0]) + grown)
    return geometry, coal.Transform3s(obj.getRotation(), obj.getTranslation())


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
        # the cylinders among the obstacles, (radius, radius, length): their distances get a second opinion
        self.cylinders = {o.name: np.asarray(o.size, dtype=float) for o in world.cell.obstacles
                          if o.shape == "cylinder" and o.name in self.obstacles}
        # each obstacle's bounding sphere radius (about its centre): a lower bound on distances
        sizes = {o.name: (o.shape, np.asarray(o.size, dtype=float)) for o in world.cell.obstacles}
        sizes |= {o.name: ("box", o.size) for o in scene_shift_obstacles(world.cell, scene)}
        self.obstacle_shape: dict[str, Shape] = {name: (*sizes.get(name, ("box", world.cell.box.size)), 0.0)
                                                 for name in self.obstacles}
        self.obstacle_radius = {name: _bounding_radius(*shape) for name, shape in self.obstacle_shape.items()}
        self._pairs: _PairBounds | None = None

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

    def nearest(self, q: np.ndarray) -> tuple[str, str, float]:
        """The pair nearest at q, as the least of clearances(q): pairs are measured in the order
        of a lower bound on their distance (their bounding spheres'), until no bound is below the
        least distance found."""
        if self._pairs is None:
            self._pairs = _PairBounds(self)
        self.world.place(q, self.moving, with_self=bool(self.self_pairs))
        pairs = self._pairs
        centres = np.array([obj.getTranslation() for obj in pairs.objects])
        bounds = np.linalg.norm(centres[pairs.first] - centres[pairs.second], axis=1) - pairs.radii
        best = (math.inf, "-", "-")
        for k in np.argsort(bounds, kind="stable"):
            if bounds[k] > best[0]:
                break
            first, second, both = pairs.names[k][0], pairs.names[k][1], pairs.cylinders[k]
            distance = pair_distance(pairs.objects[pairs.first[k]], pairs.objects[pairs.second[k]], both,
                                     pairs.shapes[k])
            if distance < best[0]:
                best = (distance, first, second)
        return best[1], best[2], best[0]

    def clearances(self, q: np.ndarray) -> list[tuple[str, str, float]]:
        """(robot body, obstacle or body, signed distance) for every checked pair at q (m)."""
        self.world.place(q, self.moving, with_self=bool(self.self_objects))
        allowed = {}
        for body, obstacle in self.scene.touching:
            allowed.setdefault(body, set()).add(obstacle)
        out: list[tuple[str, str, float]] = []
        inflate = self.world.inflate
        for name in self.moving:
            for prim, obj in self.world.bodies[name]:
                for obstacle_name, other in self.obstacles.items():
                    if obstacle_name in allowed.get(name, ()):
                        continue
                    both = ((prim.size, inflate), (self.cylinders[obstacle_name], 0.0)) if (
                        prim.kind == "cylinder" and obstacle_name in self.cylinders) else None
                    shapes = ((prim.kind, prim.size, inflate), self.obstacle_shape[obstacle_name])
                    out.append((name, obstacle_name, pair_distance(obj, other, both, shapes)))
        for a, b in self.self_pairs:
            for pa, oa in self.world.self_bodies[a]:
                for pb, ob in self.world.self_bodies[b]:
                    both = ((pa.size, inflate / 2.0), (pb.size, inflate / 2.0)) if (
                        pa.kind == pb.kind == "cylinder") else None  # each side takes half the margin
                    shapes = ((pa.kind, pa.size, inflate / 2.0), (pb.kind, pb.size, inflate / 2.0))
                    out.append((a, b, pair_distance(oa, ob, both, shapes)))
        return out


def _bounding_radius(kind: str, size: np.ndarray, inflate: float) -> float:
    """The radius of a sphere about a primitive's centre holding it grown by `inflate` on every
    side (as fcl_geometry grows it)."""
    if kind == "box":
        return float(np.linalg.norm(np.asarray(size) + 2.0 * inflate)) / 2.0
    if kind == "cylinder":
        return float(math.hypot(size[0] + inflate, size[2] / 2.0 + inflate))
    return float(size[0]) + inflate


class _PairBounds:
    """Every pair clearances() measures, in its order, with what bounds its distance from below:
    the objects' centres (read at each query) and the sum of their bounding radii."""

    def __init__(self, checker: SceneChecker) -> None:
        world, inflate = checker.world, checker.world.inflate
        allowed: dict[str, set[str]] = {}
        for body, obstacle in checker.scene.touching:
            allowed.setdefault(body, set()).add(obstacle)
        self.objects: list[fcl.CollisionObject] = []
        index: dict[int, int] = {}

        def at(obj: fcl.CollisionObject) -> int:
            if id(obj) not in index:
                index[id(obj)] = len(self.objects)
                self.objects.append(obj)
            return index[id(obj)]

        first, second, radii = [], [], []
        self.names: list[tuple[str, str]] = []
        self.cylinders: list = []
        self.shapes: list[tuple[Shape, Shape]] = []
        for name in checker.moving:
            for prim, obj in world.bodies[name]:
                for obstacle_name, other in checker.obstacles.items():
                    if obstacle_name in allowed.get(name, ()):
                        continue
                    first.append(at(obj))
                    second.append(at(other))
                    radii.append(_bounding_radius(prim.kind, prim.size, inflate)
                                 + checker.obstacle_radius[obstacle_name])
                    self.shapes.append(((prim.kind, prim.size, inflate), checker.obstacle_shape[obstacle_name]))
                    self.names.append((name, obstacle_name))
                    self.cylinders.append(((prim.size, inflate), (checker.cylinders[obstacle_name], 0.0))
                                          if prim.kind == "cylinder" and obstacle_name in checker.cylinders else None)
        for a, b in checker.self_pairs:
            for pa, oa in world.self_bodies[a]:
                for pb, ob in world.self_bodies[b]:
                    first.append(at(oa))
                    second.append(at(ob))
                    radii.append(_bounding_radius(pa.kind, pa.size, inflate / 2.0)
                                 + _bounding_radius(pb.kind, pb.size, inflate / 2.0))
                    self.shapes.append(((pa.kind, pa.size, inflate / 2.0), (pb.kind, pb.size, inflate / 2.0)))
                    self.names.append((a, b))
                    self.cylinders.append(((pa.size, inflate / 2.0), (pb.size, inflate / 2.0))
                                          if pa.kind == pb.kind == "cylinder" else None)
        self.first, self.second = np.array(first, dtype=int), np.array(second, dtype=int)
        self.radii = np.array(radii)
